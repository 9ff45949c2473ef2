"""Shader programs from render/shaders/*.glsl, and the buffer-less full-viewport triangle."""
from __future__ import annotations

from functools import cache
from pathlib import Path

import moderngl

SHADERS = Path(__file__).with_name("shaders")


@cache
def shader_source(name: str) -> str:
    """The text of ``render/shaders/<name>``."""
    return (SHADERS / name).read_text()


def build_program(ctx: moderngl.Context, vertex: str, fragment: str,
                  defines: dict[str, int] | None = None, **uniforms) -> moderngl.Program:
    """Compile two shader files; ``defines`` go in after each ``#version`` line."""
    def source(name: str) -> str:
        version, rest = shader_source(name).split("\n", 1)
        lines = [f"#define {key} {value}" for key, value in (defines or {}).items()]
        return "\n".join([version, *lines, rest])

    program = ctx.program(vertex_shader=source(vertex), fragment_shader=source(fragment))
    set_uniforms(program, **uniforms)
    return program


def set_uniforms(program: moderngl.Program, **values) -> None:
    """Set uniforms by name, skipping those the compiler removed as unused in this variant."""
    for name, value in values.items():
        member = program.get(name, None)
        if member is not None:
            member.value = value


def fullscreen_program(ctx: moderngl.Context, fragment: str,
                       **uniforms) -> tuple[moderngl.Program, moderngl.VertexArray]:
    """``fullscreen.vert.glsl`` with ``fragment``, and its vertex array.

    Draw with ``vao.render(vertices=3)``; release both.
    """
    program = build_program(ctx, "fullscreen.vert.glsl", fragment, **uniforms)
    return program, ctx.vertex_array(program, [])
