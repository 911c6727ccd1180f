"""Level of detail for large scenes: selection with smooth cross-fades, culling, impostors,
and the LOD-aware frame (see docs/lod_viewer.md).

    select.LodSettings / projected_size_px / select_lod / draw_lists
    cull.cull_spheres / frustum_planes
    impostor.bake_impostor                    octahedral impostor atlases (cached)
    renderer.LodRenderer                      cull → select → shadow → levels → sky (HDR)

Submodules are imported on use (the GL ones need moderngl, selection and culling do not).
"""
