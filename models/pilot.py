"""PiLoT end to end as one ``nn.Module``: features of query and reference, 3D anchors lifted from the
reference depth, and JNGO from the prior hypotheses (papers/000). Training and evaluation call it;
export writes only its feature extractor (``net``), the runtime re-implements the rest in numpy."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import torch
from torch import Tensor, nn

from models.geometry import project, split_pose
from models.lm import JNGO, LevelInputs, LMOutput, sample_maps, scale_intrinsics
from models.mobileone_unet import MobileOneUNet
from models.pose_sampling import recenter, rotation_aware_hypotheses, sample_anchors

LEVEL_SCALES = (0.25, 0.5, 1.0)  # coarse to fine, as MobileOneUNet's pyramid


def image_gradient_magnitude(image: Tensor) -> Tensor:
    """|grad| of the grey image [B,H,W]: anchors favour textured pixels (they constrain the pose)."""
    grey = image.mean(1)
    gx = torch.zeros_like(grey)
    gy = torch.zeros_like(grey)
    gx[:, :, 1:-1] = grey[:, :, 2:] - grey[:, :, :-2]
    gy[:, 1:-1] = grey[:, 2:] - grey[:, :-2]
    return (gx * gx + gy * gy).sqrt()


@dataclass
class Localization:
    """LM result plus what the loss and the metrics need, all in the re-centred frame."""

    lm: LMOutput
    origin: Tensor  # [B,3] float64: world = recentred + origin
    anchors: Tensor  # [B,N,3] recentred
    anchor_valid: Tensor  # [B,N]
    T_init: Tensor  # [B,M,4,4] recentred hypotheses
    pyramid_query: list[tuple[Tensor, Tensor]]

    def to_recentred(self, T_world: Tensor) -> Tensor:
        """World poses [B,...,4,4] in this localisation's re-centred frame (``t' = t + R o``)."""
        T = T_world.double().clone()
        extra = T.ndim - 3
        o = self.origin.reshape(self.origin.shape[:1] + (1,) * extra + (3, 1))
        T[..., :3, 3] = T[..., :3, 3] + (T[..., :3, :3] @ o)[..., 0]
        return T

    def to_world(self, T_recentred: Tensor) -> Tensor:
        """Undo the re-centring of poses: ``T_world = T' @ translate(-origin)``."""
        T = T_recentred.double().clone()
        extra = T.ndim - 3
        o = self.origin.reshape(self.origin.shape[:1] + (1,) * extra + (3, 1))
        T[..., :3, 3] = T[..., :3, 3] - (T[..., :3, :3] @ o)[..., 0]
        return T


class PiLoT(nn.Module):
    """Feature extractor + JNGO. Poses are world->camera ``T_cw`` [B,4,4] (float64 recommended).

    For export it stands for its feature extractor: the ONNX graph is ``net`` (reparameterised).
    """

    family = "pilot"

    def __init__(
        self,
        net: MobileOneUNet,
        lm: JNGO,
        n_anchors: int = 500,
        yaw_offsets_deg: Sequence[float] = (0.0,),
        pitch_offsets_deg: Sequence[float] = (0.0,),
        translation_offsets_m: Sequence[Sequence[float]] = ((0.0, 0.0, 0.0),),
        texture_weighted_anchors: bool = True,
    ):
        super().__init__()
        self.net = net
        self.lm = lm
        self.n_anchors = int(n_anchors)
        self.hypotheses = dict(
            yaw_offsets_deg=tuple(yaw_offsets_deg),
            pitch_offsets_deg=tuple(pitch_offsets_deg),
            translation_offsets_m=tuple(tuple(t) for t in translation_offsets_m),
        )
        self.texture_weighted_anchors = texture_weighted_anchors

    def levels(
        self, pyramid_query, pyramid_ref, anchors: Tensor, T_ref: Tensor, intrinsics: Tensor
    ) -> list[LevelInputs]:
        """Per level: query maps, and the reference features/confidences sampled at the anchors."""
        R, t = split_pose(T_ref)
        points_ref = anchors @ R.transpose(-1, -2) + t[:, None]
        out = []
        for (fq, cq), (fr, cr), scale in zip(pyramid_query, pyramid_ref, LEVEL_SCALES):
            K = scale_intrinsics(intrinsics, scale).to(fq.dtype)
            uv, _ = project(points_ref, K[:, None])
            ref, _, _ = sample_maps(torch.cat([fr, cr], 1).permute(0, 2, 3, 1), uv)
            out.append(LevelInputs(fq, cq, ref[..., :-1], ref[..., -1], K))
        return out

    def forward(
        self,
        query_image: Tensor,
        ref_image: Tensor,
        ref_depth: Tensor,
        intrinsics: Tensor,
        T_ref: Tensor,
        T_prior: Tensor,
        hypotheses: bool = True,
        generator: torch.Generator | None = None,
    ) -> Localization:
        """Localise the query given a reference render (RGB + depth at ``T_ref``) and the prior pose."""
        B = query_image.shape[0]
        pyramid = self.net(torch.cat([query_image, ref_image], 0))
        pyramid_q = [(f[:B], c[:B]) for f, c in pyramid]
        pyramid_r = [(f[B:], c[B:]) for f, c in pyramid]
        return self.localize_pyramids(
            pyramid_q, pyramid_r, ref_image, ref_depth, intrinsics, T_ref, T_prior, hypotheses, generator
        )

    def localize_pyramids(
        self,
        pyramid_q: list[tuple[Tensor, Tensor]],
        pyramid_r: list[tuple[Tensor, Tensor]],
        ref_image: Tensor,
        ref_depth: Tensor,
        intrinsics: Tensor,
        T_ref: Tensor,
        T_prior: Tensor,
        hypotheses: bool = True,
        generator: torch.Generator | None = None,
    ) -> Localization:
        """JNGO on given feature pyramids (learned ones, or e.g. grey intensities for the baseline)."""
        weights = image_gradient_magnitude(ref_image) if self.texture_weighted_anchors else None
        anchors_w, _, valid = sample_anchors(
            ref_depth.double(), intrinsics.double(), T_ref.double(), self.n_anchors, weights, generator
        )
        T_init = (
            rotation_aware_hypotheses(T_prior.double(), **self.hypotheses)
            if hypotheses
            else T_prior.double()[:, None]
        )
        origin, anchors, (T_ref_c, T_init_c) = recenter(anchors_w, T_ref, T_init)
        dtype = pyramid_q[0][0].dtype
        anchors, T_ref_c, T_init_c = anchors.to(dtype), T_ref_c.to(dtype), T_init_c.to(dtype)
        levels = self.levels(pyramid_q, pyramid_r, anchors, T_ref_c, intrinsics.to(dtype))
        for level in levels:  # anchors without depth carry no weight
            level.ref_confidence = level.ref_confidence * valid.to(dtype)
        result = self.lm(levels, anchors, T_init_c)
        return Localization(result, origin, anchors, valid, T_init_c, pyramid_q)

    # --- export protocol: delegated to the feature extractor ---
    def export_module(self) -> nn.Module:
        return self.net.export_module()

    def export_spec(self):
        spec = self.net.export_spec()
        spec.preprocessing = {
            **spec.preprocessing,
            "n_anchors": self.n_anchors,
            "lm_iterations": list(self.lm.iterations),
            "robust": self.lm.robust,
            "robust_scale": self.lm.robust_scale,
            "damping": self.lm.log_damping.exp().tolist(),
            "keep_top_k": self.lm.keep_top_k,
            **{k: [list(t) if isinstance(t, tuple) else t for t in v] for k, v in self.hypotheses.items()},
        }
        return spec

    def random_export_inputs(self, batch_size: int, generator: torch.Generator) -> tuple[Tensor]:
        return self.net.random_export_inputs(batch_size, generator)

    def parity_inputs(self, generator: torch.Generator) -> tuple[Tensor]:
        return self.net.parity_inputs(generator)


def grey_pyramid(image: Tensor) -> list[tuple[Tensor, Tensor]]:
    """Raw grey intensities at 1/4, 1/2, 1 with confidence 1: the "LM on pixels" baseline's features."""
    grey = image.mean(1, keepdim=True)
    out = []
    for scale in LEVEL_SCALES:
        g = grey if scale == 1.0 else torch.nn.functional.interpolate(grey, scale_factor=scale, mode="area")
        out.append((g, torch.ones_like(g)))
    return out
