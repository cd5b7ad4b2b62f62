"""What Blender's own importers make of an output folder's material files: the numbers that
docs/materials.md quotes for Blender, from the node trees Blender builds (no render).

For ``material.gltf`` (*File → Import → glTF 2.0*) and ``material.usda`` (*File → Import →
USD*), each imported object's scale (and its parents'), size in metres, UV maps and their
range, and per material the image nodes with their colour spaces, the Mapping, UV Map, Normal
Map and Displacement nodes with their settings, and the material's displacement method; then the
texture's repeat on the imported tile and on a mesh of your own whose UVs are in metres.

Runs in a virtual environment with Blender's ``bpy`` module, as ``scripts/check_blender.py``
does (see docs/materials.md)::

    leather-warp generate --quick --out out
    ~/venv-bpy/bin/python scripts/blender_import.py --maps out

Prints a report; exits 0, or 2 on bad input (a folder without the material files, no bpy).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path


def _world_scale(obj) -> tuple[float, float, float]:
    sx = sy = sz = 1.0
    while obj is not None:
        sx, sy, sz = sx * obj.scale[0], sy * obj.scale[1], sz * obj.scale[2]
        obj = obj.parent
    return sx, sy, sz


def _socket_value(node, name: str):
    socket = node.inputs.get(name)
    if socket is None:
        return None
    if socket.is_linked:
        return "linked"
    value = socket.default_value
    try:
        return tuple(round(float(v), 6) for v in value)
    except TypeError:
        return round(float(value), 6)


def _material_lines(material) -> list[str]:
    lines = [f"  material {material.name!r}: displacement method "
             f"{getattr(material, 'displacement_method', getattr(material.cycles, 'displacement_method', '?'))}"]
    for node in sorted(material.node_tree.nodes, key=lambda n: n.name):
        if node.type == "TEX_IMAGE" and node.image is not None:
            lines.append(f"    image {Path(node.image.filepath).name}: colour space {node.image.colorspace_settings.name}")
        elif node.type == "MAPPING":
            lines.append(f"    Mapping {node.name!r}: scale {_socket_value(node, 'Scale')}, "
                         f"location {_socket_value(node, 'Location')}")
        elif node.type == "UVMAP":
            lines.append(f"    UV Map node {node.name!r}: reads {node.uv_map!r}")
        elif node.type == "NORMAL_MAP":
            lines.append(f"    Normal Map {node.name!r}: {node.space.lower()} space, UV map {node.uv_map!r}, "
                         f"strength {_socket_value(node, 'Strength')}")
        elif node.type == "DISPLACEMENT":
            lines.append(f"    Displacement {node.name!r}: midlevel {_socket_value(node, 'Midlevel')}, "
                         f"scale {_socket_value(node, 'Scale')}, space {node.space.lower()}")
    return lines


def _mapping_scale(material) -> float | None:
    """The u scale of the material's Mapping node (UV units to texture repeats), None without one."""
    for node in material.node_tree.nodes:
        if node.type == "MAPPING" and not node.inputs["Scale"].is_linked:
            return float(node.inputs["Scale"].default_value[0])
    return None


def report(bpy, path: Path, importer) -> list[str]:
    """Import ``path`` into an empty scene with ``importer`` and describe what came in."""
    bpy.ops.wm.read_factory_settings(use_empty=True)
    importer(filepath=str(path))
    lines = [f"{path.name}:"]
    materials = []
    for obj in sorted(bpy.context.scene.objects, key=lambda o: o.name):
        scale = _world_scale(obj)
        lines.append(f"  object {obj.name!r} ({obj.type.lower()}): scale {tuple(round(s, 6) for s in obj.scale)}, "
                     f"in the world {tuple(round(s, 6) for s in scale)}")
        if obj.type != "MESH":
            continue
        size = [round(d, 6) for d in obj.dimensions]
        lines.append(f"    size in the world {size[0]} x {size[1]} m")
        for layer in obj.data.uv_layers:
            us = [d.uv[0] for d in layer.data]
            lines.append(f"    UV map {layer.name!r}: u from {min(us):g} to {max(us):g}")
            span = max(us) - min(us)
            for slot in obj.material_slots:
                material = slot.material
                if material is None or material.node_tree is None:
                    continue
                if material not in materials:
                    materials.append(material)
                mapping = _mapping_scale(material) or 1.0
                if span > 0:
                    lines.append(f"    texture repeat on this object: every {100 * obj.dimensions[0] / (span * mapping):.4g} "
                                 f"cm ({span * mapping:g} repeats across it)")
                lines.append(f"    on a mesh of your own whose UVs are in metres: every {100 / mapping:.4g} cm")
    for material in materials:
        lines.extend(_material_lines(material))
    return lines


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--maps", required=True, help="folder with material.gltf and/or material.usda")
    args = parser.parse_args(argv)
    maps = Path(args.maps)
    files = [maps / n for n in ("material.gltf", "material.usda") if (maps / n).is_file()]
    if not files:
        print(f"blender_import: error: --maps = {str(maps)!r} has neither material.gltf nor material.usda: run "
              "'leather-warp generate' (or 'leather-warp export') first", file=sys.stderr)
        return 2
    try:
        import bpy
    except ImportError:
        print("blender_import: error: no bpy module here: run it with the Python of a venv that has "
              "'pip install bpy'", file=sys.stderr)
        return 2
    print(f"Blender {bpy.app.version_string}")
    for path in files:
        importer = bpy.ops.import_scene.gltf if path.suffix == ".gltf" else bpy.ops.wm.usd_import
        for line in report(bpy, path, importer):
            print(line)
    return 0


if __name__ == "__main__":
    sys.exit(main())
