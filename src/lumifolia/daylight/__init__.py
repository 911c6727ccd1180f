"""Time in the user's hands (issue 17 item 3): a scene at any hour without baking again.

    place.scene_place(scene)            where the scene is on the Earth (and its time zone)
    clock.parse_time(text, place)       ISO 8601 → an aware datetime (naive = local civil time)
    clock.sky_at(place, when, ...)      the physical sky (Hosek–Wilkie, twilight) at that time
    relit.relit_at(baked, sky)          the bake relit (lumifolia.bake.relight) under that sky
    animate / shadows                   `lumifolia animate`, `lumifolia shadows`

docs/daylight.md has the decisions (time zones, night, exposure) and the measured numbers.
"""
