"""Dear ImGui's draw data drawn with moderngl (no PyOpenGL).

imgui-bundle's own Python backends draw through PyOpenGL, which this project does
not depend on; this is the same renderer on moderngl: one vertex and one index
buffer grown as needed, one program (``shaders/viewer_imgui.*``), textures created
and updated through Dear ImGui 1.92's texture protocol (``RendererHasTextures``), and
one scissored indexed draw per command. GL state it changes (blend, scissor,
viewport) is put back as moderngl's defaults for the next frame.
"""

from __future__ import annotations

import ctypes

import moderngl
import numpy as np
from imgui_bundle import imgui

from rif.gl.programs import get_program

INITIAL_BYTES = 1 << 16


class ImguiRenderer:
    """Draw ``imgui.get_draw_data()`` into the current framebuffer of ``ctx``."""

    def __init__(self, ctx: moderngl.Context) -> None:
        self.ctx = ctx
        self.io = imgui.get_io()
        self.prog = get_program(ctx, "viewer_imgui.vert", "viewer_imgui.frag")
        self.prog["u_texture"].value = 0
        self.vbo = ctx.buffer(reserve=INITIAL_BYTES, dynamic=True)
        self.ibo = ctx.buffer(reserve=INITIAL_BYTES, dynamic=True)
        if imgui.VERTEX_SIZE != 20 or imgui.INDEX_SIZE not in (2, 4):
            raise RuntimeError(f"unexpected ImGui vertex/index sizes {imgui.VERTEX_SIZE}, "
                               f"{imgui.INDEX_SIZE}")
        self.vao = ctx.vertex_array(
            self.prog, [(self.vbo, "2f 2f 4f1", "in_position", "in_uv", "in_colour")],
            index_buffer=self.ibo, index_element_size=imgui.INDEX_SIZE,
        )
        self.textures: dict[int, moderngl.Texture] = {}
        self.io.backend_flags |= imgui.BackendFlags_.renderer_has_textures
        limit = int(ctx.info["GL_MAX_TEXTURE_SIZE"])
        platform = imgui.get_platform_io()
        platform.renderer_texture_max_width = limit
        platform.renderer_texture_max_height = limit

    # -- textures (Dear ImGui 1.92 protocol) -------------------------------------------
    def _update_textures(self) -> None:
        for tex in imgui.get_platform_io().textures:
            if tex.status != imgui.ImTextureStatus.ok:
                self._update_texture(tex)

    def _update_texture(self, tex) -> None:
        status = tex.status
        if status == imgui.ImTextureStatus.want_create:
            pixels = np.ascontiguousarray(tex.get_pixels_array(), np.uint8)
            texture = self.ctx.texture((tex.width, tex.height), 4, pixels.tobytes())
            texture.filter = (moderngl.LINEAR, moderngl.LINEAR)
            texture.repeat_x = texture.repeat_y = False
            self.textures[texture.glo] = texture
            tex.set_tex_id(texture.glo)
            tex.status = imgui.ImTextureStatus.ok
        elif status == imgui.ImTextureStatus.want_updates:
            texture = self.textures[tex.tex_id]
            full = tex.get_pixels_array().reshape(tex.height, tex.width, 4)
            for r in tex.updates:
                block = np.ascontiguousarray(full[r.y:r.y + r.h, r.x:r.x + r.w])
                texture.write(block.tobytes(), viewport=(r.x, r.y, r.w, r.h))
            tex.status = imgui.ImTextureStatus.ok
        elif status == imgui.ImTextureStatus.want_destroy:
            texture = self.textures.pop(tex.tex_id, None)
            if texture is not None:
                texture.release()
            tex.set_tex_id(0)
            tex.status = imgui.ImTextureStatus.destroyed

    # -- drawing -----------------------------------------------------------------------
    def _write(self, buffer: moderngl.Buffer, address: int, nbytes: int) -> None:
        if nbytes > buffer.size:
            buffer.orphan(max(nbytes, 2 * buffer.size))
        buffer.write(ctypes.string_at(address, nbytes))

    def render(self, draw_data) -> None:
        """Draw one frame's ImGui draw data; the framebuffer is the current one."""
        self._update_textures()
        io = self.io
        dw, dh = io.display_size
        sx, sy = io.display_framebuffer_scale
        fb_w, fb_h = int(dw * sx), int(dh * sy)
        if fb_w <= 0 or fb_h <= 0:
            return
        ctx = self.ctx
        self.prog["u_projection"].write(np.array([
            2.0 / dw, 0, 0, 0,  0, -2.0 / dh, 0, 0,  0, 0, -1, 0,  -1, 1, 0, 1,
        ], np.float32).tobytes())
        ctx.enable(moderngl.BLEND)
        ctx.blend_equation = moderngl.FUNC_ADD
        ctx.blend_func = (moderngl.SRC_ALPHA, moderngl.ONE_MINUS_SRC_ALPHA,
                          moderngl.ONE, moderngl.ONE_MINUS_SRC_ALPHA)
        ctx.disable(moderngl.DEPTH_TEST | moderngl.CULL_FACE)
        ctx.viewport = (0, 0, fb_w, fb_h)
        try:
            for cmds in draw_data.cmd_lists:
                self._write(self.vbo, cmds.vtx_buffer.data_address(),
                            cmds.vtx_buffer.size() * imgui.VERTEX_SIZE)
                self._write(self.ibo, cmds.idx_buffer.data_address(),
                            cmds.idx_buffer.size() * imgui.INDEX_SIZE)
                for cmd in cmds.cmd_buffer:
                    self._draw_command(cmd, sx, sy, fb_w, fb_h)
        finally:
            ctx.scissor = None
            ctx.disable(moderngl.BLEND)
            ctx.blend_func = moderngl.DEFAULT_BLENDING

    def _draw_command(self, cmd, sx: float, sy: float, fb_w: int, fb_h: int) -> None:
        x0, y0, x1, y1 = cmd.clip_rect
        x0, y0 = max(0, int(x0 * sx)), max(0, int(y0 * sy))
        x1, y1 = min(fb_w, int(x1 * sx)), min(fb_h, int(y1 * sy))
        if x1 <= x0 or y1 <= y0 or cmd.elem_count == 0:
            return
        texture = self.textures.get(cmd.get_tex_id())
        if texture is None:
            return  # a texture this renderer does not own: nothing to sample
        texture.use(0)
        self.ctx.scissor = (x0, fb_h - y1, x1 - x0, y1 - y0)
        self.vao.render(moderngl.TRIANGLES, vertices=cmd.elem_count, first=cmd.idx_offset)

    def release(self) -> None:
        for texture in self.textures.values():
            texture.release()
        self.textures.clear()
        self.vao.release()
        self.vbo.release()
        self.ibo.release()
