"""Rendering: meshes, cameras and lights, the GL context, the BTF shaders and a CPU reference."""
