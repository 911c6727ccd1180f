"""Everything a Scene needs on the GPU, built once and reused for every frame of that scene."""

from __future__ import annotations

from dataclasses import dataclass

import moderngl
import numpy as np

from lumifolia.render.environment import instance_env_texels
from lumifolia.render.resources import InstanceSet, ModelGPU, PartGPU, SkyTexture, TerrainGPU
from lumifolia.scene.types import PlacedSpecies, Scene
from lumifolia.transfer.types import Transfer


@dataclass
class SpeciesGPU:
    species: PlacedSpecies
    model: ModelGPU
    instances: InstanceSet


class SceneGPU:
    """Model uploads (one per distinct PlantModel), instance sets, terrain, sky; plus VAO cache."""

    def __init__(
        self,
        ctx: moderngl.Context,
        scene: Scene,
        transfers: dict[str, Transfer | None],
        terrain_transfer: np.ndarray | None,
        order: int,
    ):
        self.ctx = ctx
        self.scene = scene
        self.models: dict[int, ModelGPU] = {}
        self.species: list[SpeciesGPU] = []
        for sp in scene.species:
            if sp.count == 0:
                continue
            key = id(sp.model)
            if key not in self.models:
                self.models[key] = ModelGPU(ctx, sp.model, transfers.get(sp.name), order)
            mg = self.models[key]
            local = scene.env_sh.get(sp.name) if scene.env_sh else None
            texels = instance_env_texels(sp.world_from_object, scene.sky, mg.order, local)
            self.species.append(SpeciesGPU(sp, mg, InstanceSet(ctx, sp.world_from_object, texels)))
        self.terrain: TerrainGPU | None = None
        self.terrain_instances: InstanceSet | None = None
        if scene.terrain is not None:
            t_order = order
            if terrain_transfer is not None:
                t_order = int(round(np.sqrt(terrain_transfer.shape[1])))
            self.terrain = TerrainGPU(ctx, scene.terrain, terrain_transfer, t_order)
            ident = np.eye(4, dtype=np.float32)[None]
            self.terrain_instances = InstanceSet(
                ctx, ident, instance_env_texels(ident, scene.sky, t_order)
            )
        self.sky = SkyTexture(ctx, scene.sky.residual)
        self._vaos: dict[tuple, moderngl.VertexArray] = {}
        self.n_triangles = sum(s.model.n_triangles * s.instances.count for s in self.species) + (
            self.terrain.n_triangles if self.terrain else 0
        )
        self.n_instances = sum(s.instances.count for s in self.species)

    def part_vao(
        self, prog: moderngl.Program, part: PartGPU, inst: InstanceSet
    ) -> moderngl.VertexArray:
        key = (id(prog), id(part), id(inst))
        vao = self._vaos.get(key)
        if vao is None:
            vao = _vao(self.ctx, prog, part.vbo, part.ibo, inst, terrain=False)
            self._vaos[key] = vao
        return vao

    def terrain_vao(self, prog: moderngl.Program) -> moderngl.VertexArray:
        key = (id(prog), "terrain")
        vao = self._vaos.get(key)
        if vao is None:
            assert self.terrain is not None and self.terrain_instances is not None
            vao = _vao(
                self.ctx,
                prog,
                self.terrain.vbo,
                self.terrain.ibo,
                self.terrain_instances,
                terrain=True,
            )
            self._vaos[key] = vao
        return vao

    def release(self) -> None:
        for vao in self._vaos.values():
            vao.release()
        for m in self.models.values():
            m.release()
        for s in self.species:
            s.instances.release()
        if self.terrain is not None:
            self.terrain.release()
            self.terrain_instances.release()
        self.sky.release()


def _vao(ctx, prog, vbo, ibo, inst: InstanceSet, terrain: bool) -> moderngl.VertexArray:
    """VAO with only the attributes the program uses (moderngl's '/v' skip for the rest)."""
    names = ["in_position", "in_normal", "in_tangent", "in_uv"] + (["in_color"] if terrain else [])
    sizes = [3, 3, 4, 2] + ([3] if terrain else [])
    fmt, used = [], []
    for name, size in zip(names, sizes, strict=True):
        if name in prog:
            fmt.append(f"{size}f")
            used.append(name)
        else:
            fmt.append(f"{4 * size}x")
    content = [(vbo, " ".join(fmt), *used)]
    inst_used = [n for n in ("i_m0", "i_m1", "i_m2", "i_m3") if n in prog]
    if inst_used:
        content.append((inst.buffer, "4f 4f 4f 4f/i", "i_m0", "i_m1", "i_m2", "i_m3"))
    return ctx.vertex_array(prog, content, index_buffer=ibo, index_element_size=4)
