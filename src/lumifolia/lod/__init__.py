"""Level-of-detail policy for large scenes (numpy only; the renderer draws): selection with
smooth cross-fades, culling, the level chain, the per-frame draw plan, impostor atlas data
(see docs/lod_viewer.md).

    select.LodSettings / projected_size_px / select_lod     levels by projected size
    cull.cull_spheres / frustum_planes                      view-frustum culling
    plan.plan_frame / InstanceBounds / Batch                per species × level draw lists
    levels.mesh_levels                                      full + simplified meshes
    impostor.ImpostorAtlas / hemi_oct_*                     atlas data, octahedral maths
    reproject.nearest_vertex_transfer                       level-0 transfer for a level
    commands                                                ``lumifolia lod check``
"""
