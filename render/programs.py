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


def fullscreen_program(ctx: moderngl.Context, fragment: str,
                       **uniforms) -> tuple[moderngl.Program, moderngl.VertexArray]:
    """A program of ``fullscreen.vert.glsl`` and ``fragment``, with its vertex array.

    ``uniforms`` are set once (sampler units, say). Draw with ``vao.render(vertices=3)``;
    release both.
    """
    program = ctx.program(vertex_shader=shader_source("fullscreen.vert.glsl"),
                          fragment_shader=shader_source(fragment))
    for name, value in uniforms.items():
        program[name] = value
    return program, ctx.vertex_array(program, [])
