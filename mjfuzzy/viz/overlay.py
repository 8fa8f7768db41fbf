"""What is drawn over and beside a frame: the text overlay (k, t and the current
masses) and the plot panel (x, x_hat and u with a moving cursor)."""

from __future__ import annotations

import numpy as np

__all__ = ["TextOverlay", "overlay_lines", "PlotPanel"]


class TextOverlay:
    """White text with a dark shadow in the top-left corner.

    Each distinct line is rasterized once (PIL) and cached as an alpha mask, so a frame
    costs one fresh line (k, t) and array blends, not a full text render per line.
    """

    def __init__(self, height: int):
        from PIL import ImageFont  # deferred: the overlay's fonts: only when rendering

        try:
            self.font = ImageFont.load_default(size=max(12, height // 30))
        except TypeError:  # Pillow < 10.1
            self.font = ImageFont.load_default()
        self.step = int(getattr(self.font, "size", 11) * 1.25)
        self._cache = {}

    def _mask(self, line):
        if line not in self._cache:
            from PIL import Image, ImageDraw  # deferred: the overlay's fonts: only when rendering

            left, top, right, bottom = self.font.getbbox(line or " ")
            img = Image.new("L", (right + 2, bottom + 2), 0)
            ImageDraw.Draw(img).text((0, 0), line, fill=255, font=self.font)
            self._cache[line] = np.asarray(img, dtype=np.float32)[..., None] / 255.0
            if len(self._cache) > 256:  # the k/t line changes every frame
                self._cache.pop(next(iter(self._cache)))
        return self._cache[line]

    def draw(self, frame, lines):
        out = frame.copy()
        y = 6
        for line in lines:
            a = self._mask(line)
            h = min(a.shape[0], out.shape[0] - y - 1)
            w = min(a.shape[1], out.shape[1] - 9)
            if h <= 0 or w <= 0:
                break
            a = a[:h, :w]
            shadow = out[y + 1:y + 1 + h, 9:9 + w].astype(np.float32)
            out[y + 1:y + 1 + h, 9:9 + w] = (shadow * (1 - a)).astype(np.uint8)
            region = out[y:y + h, 8:8 + w].astype(np.float32)
            out[y:y + h, 8:8 + w] = (region * (1 - a) + 255.0 * a).astype(np.uint8)
            y += self.step
        return out


def overlay_lines(traj, k, hist):
    t = k * traj.config["dt"]
    masses = "  ".join(f"{n} = {v:g} kg" for n, v in hist[k].items()
                       if traj.config["params"][n]["unit"] == "kg")
    return [f"{traj.config['scenario']} on {traj.config['plant']['name']}",
            f"k = {k:4d}   t = {t:5.2f} s", masses]


class PlotPanel:
    """x, x_hat and u drawn once; each frame only moves a cursor (cheap)."""

    def __init__(self, traj, height):
        import matplotlib  # deferred: matplotlib: ~0.5 s to import, only for the plot panel

        matplotlib.use("Agg")
        # deferred: matplotlib: ~0.5 s to import, only for the plot panel
        import matplotlib.pyplot as plt

        n, m = traj.x.shape[1], traj.u.shape[1]
        width = int(height * 1.1)
        fig, axes = plt.subplots(n + 1, 1, figsize=(width / 100, height / 100), dpi=100,
                                 sharex=True)
        k = np.arange(traj.x.shape[0])
        for i in range(n):
            axes[i].plot(k, traj.x[:, i], lw=1.2, label=f"x{i + 1}")
            axes[i].plot(k, traj.x_hat[:, i], "--", lw=0.9, label=f"x̂{i + 1}")
            axes[i].set_ylabel(f"x{i + 1}", fontsize=7)
        for j in range(m):
            axes[n].plot(np.arange(traj.u.shape[0]), traj.u[:, j], lw=1.0, label=f"u{j + 1}")
        axes[n].set_yscale("symlog", linthresh=1.0)
        axes[n].set_ylabel("u", fontsize=7)
        axes[n].set_xlabel("k", fontsize=7)
        for ax in axes:
            ax.tick_params(labelsize=6)
            ax.grid(alpha=0.3)
        axes[0].legend(fontsize=6, loc="upper right", ncol=2)
        fig.tight_layout(pad=0.4)
        fig.canvas.draw()
        self.image = np.asarray(fig.canvas.buffer_rgba())[..., :3].copy()
        self.boxes = []
        H = self.image.shape[0]
        for ax in axes:
            (x0, y0), (x1, y1) = ax.get_window_extent().get_points()
            self.boxes.append((ax, int(H - y1), int(H - y0)))
        plt.close(fig)

    def at(self, k):
        img = self.image.copy()
        for ax, top, bottom in self.boxes:
            px = int(round(ax.transData.transform((k, 0))[0]))
            if 0 <= px < img.shape[1]:
                img[top:bottom, max(px - 1, 0):px + 1] = (220, 40, 40)
        return img
