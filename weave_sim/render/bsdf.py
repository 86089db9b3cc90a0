"""``weave_bsstdf``: the fitted BSSTDF of a woven sheet as a Mitsuba 3 BSDF plugin.

Load it as ``{"type": "weave_bsstdf", "transmission": "T.params.json", "reflection":
"R.params.json", "ballistic": "0:0.33, 30:0.29, 60:0.12, 90:0"}`` (every entry optional)
once :func:`register` has run for the current variant (importing :mod:`weave_sim.render` does it when a
variant is set). The sheet is thin and two-sided, with no refraction:

* the local frame is the shading frame: z the sheet's front normal, x the mesh's u
  direction = the weft (docs/formats.md: weft along x), y the warp;
* transmission, for directions on opposite sides: the one on the front is the model's light
  direction ω_i, the other its camera direction ω_o, f = f_T(ω_i, ω_o). Light from the back
  thus gets the front model's reciprocal, f_T,back(ω_i, ω_o) = f_T(ω_o, ω_i), which is what
  a Klems export's back block holds too, and the plugin is reciprocal for every model;
* reflection, for directions on one side: the fitted reflect-lobe, the back side mirrored
  from the front (one fit describes both faces);
* ``ballistic``: the unscattered straight-through part T_b(ϑ) as a Null (pass-through)
  component, linear in the polar angle ϑ (degrees) between the listed points;
* energy: f is scaled down where the models' directional albedo R + T would exceed 1 − T_b
  (:mod:`weave_sim.render.energy`, with the cap at both directions of a pair: symmetric), so
  R + T + T_b ≤ 1 even for a fit extrapolated past its data; a physical fit is unchanged;
* colour: in an RGB variant f is multiplied per channel by the fit's ``channels.scale``
  (:attr:`weave_sim.render.model_terms.SideModel.channel_scale`; a monochrome variant renders the
  channel-mean fit) and by the optional textures ``texture`` (seen from the front) and
  ``texture_back`` (seen from the back), the drawdown of :mod:`weave_sim.render.texture` with mean 1
  per channel. The ballistic part stays colourless (light through the gaps). The energy cap
  is that of the channel-mean fit.

Mitsuba's ``eval`` returns f |cos ϑ_o| with ϑ_o the angle of ``wo``; ``sample`` picks a term
with probability proportional to its weight at the known direction (the ballistic part by
T_b), then samples that term's density exactly (:mod:`weave_sim.render.lobes`), folded onto the half
where the term's side lives (a lobe's tail past the sheet's plane is mirrored back, so no
sample is wasted); ``pdf`` is that mixture's density, zero where f is. Units: f in sr⁻¹, angles in degrees in the properties.
"""

from __future__ import annotations

import math

from weave_sim.render.model_terms import SideModel, load_side_model
from weave.errors import InputError

PLUGIN_NAME = "weave_bsstdf"
_registered: set[str] = set()


def parse_ballistic(text: str) -> list[tuple[float, float]]:
    """``"ϑ:T_b, ϑ:T_b, ..."`` (degrees, ascending, in [0, 90]; T_b in [0, 1]) as a list of pairs.

    A single number is a constant T_b at every angle.

    >>> parse_ballistic("0:0.3, 90:0")
    [(0.0, 0.3), (90.0, 0.0)]
    """
    text = (text or "").strip()
    if not text:
        return []
    try:
        if ":" not in text:
            value = float(text)
            pairs = [(0.0, value), (90.0, value)]
        else:
            pairs = [tuple(float(x) for x in item.split(":")) for item in text.replace(";", ",").split(",")
                     if item.strip()]
    except ValueError:
        raise InputError(f"ballistic must read 'angle:T_b, angle:T_b, ...' (degrees), not {text!r}",
                         section="ballistic") from None
    angles = [a for a, _ in pairs]
    if (any(len(p) != 2 for p in pairs) or angles != sorted(angles) or len(set(angles)) != len(angles)
            or not all(0.0 <= a <= 90.0 for a in angles) or not all(0.0 <= t <= 1.0 for _, t in pairs)):
        raise InputError(f"ballistic needs ascending distinct angles in [0, 90] deg with T_b in [0, 1], not {text!r}",
                         section="ballistic")
    return pairs


def register() -> None:
    """Register ``weave_bsstdf`` and ``weave_bsstdf_regions`` (:mod:`weave_sim.render.regions`: a fit per weave
    region) for the current Mitsuba variant (once per variant)."""
    import mitsuba as mi

    from weave_sim.render import regions

    variant = mi.variant()
    if variant is None:
        raise RuntimeError("set a Mitsuba variant before registering weave_bsstdf")
    if variant not in _registered:
        for name, make_class in ((PLUGIN_NAME, _plugin_class), (regions.PLUGIN_NAME, regions.plugin_class)):
            cls = make_class()
            mi.register_bsdf(name, lambda props, cls=cls: cls(props))
        _registered.add(variant)


def _plugin_class():
    """The plugin class, built for the current variant (``mi.BSDF`` and the array types are per variant)."""
    import drjit as dr
    import mitsuba as mi

    import numpy as np

    from weave_sim.render import lobes as L
    from weave_sim.render.energy import CAP_NODES, albedo_tables, cap_table

    Flags = mi.BSDFFlags
    T_FLAGS = Flags.DiffuseTransmission | Flags.FrontSide | Flags.BackSide
    R_FLAGS = Flags.DiffuseReflection | Flags.FrontSide | Flags.BackSide
    N_FLAGS = Flags.Null | Flags.FrontSide | Flags.BackSide
    T_COMPONENT, R_COMPONENT, NULL_COMPONENT = 0, 1, 2

    def _mirror(w):
        """w reflected in the sheet's plane (z -> -z)."""
        return mi.Vector3f(w.x, w.y, -w.z)

    def _fold(w, side_z):
        """w moved onto the side of sign(side_z) by mirroring in the sheet's plane where needed."""
        return mi.Vector3f(w.x, w.y, dr.copysign(w.z, side_z))

    class WeaveBSSTDF(mi.BSDF):
        """The fitted models of :mod:`weave_sim.render.model_terms` as a Mitsuba BSDF (module docstring)."""

        def __init__(self, props):
            mi.BSDF.__init__(self, props)
            self.transmission = self._side(props, "transmission", "T")
            self.reflection = self._side(props, "reflection", "R")
            table = parse_ballistic(props.get("ballistic", "")) if "ballistic" in props else []
            self.ballistic = table
            if table:
                self._tb_angles = [a for a, _ in table]
                self._tb_values = mi.Float([t for _, t in table])
            self.scales = {"T": dr.opaque(mi.Float, 1.0), "R": dr.opaque(mi.Float, 1.0)}
            nodes = np.linspace(0.0, 1.0, CAP_NODES)
            tables = albedo_tables((self.transmission, self.reflection), nodes)
            self._albedo = {side: mi.Float(mean) for side, (mean, _) in tables.items()}
            cap = cap_table(tables, self._t_ballistic_numpy(nodes))
            self._cap = None if cap is None else mi.Float(cap)
            rgb = mi.is_rgb
            self.tint = {model.side: mi.Color3f(*model.channel_scale)
                         for model in (self.transmission, self.reflection)
                         if rgb and model is not None and model.channel_scale is not None}
            self.textures = [props.get(key) for key in ("texture", "texture_back") if key in props]
            if len(self.textures) == 1:  # one texture: both faces
                self.textures *= 2
            self.m_components = [T_FLAGS, R_FLAGS, N_FLAGS]
            self.m_flags = (T_FLAGS if self.transmission else 0) | (R_FLAGS if self.reflection else 0) | \
                           (N_FLAGS if table else 0)

        @staticmethod
        def _side(props, key, side) -> SideModel | None:
            if key not in props:
                return None
            path = str(props.get(key, ""))
            return load_side_model(path, side) if path else None

        def _t_ballistic_numpy(self, cos_abs):
            """T_b at |cos ϑ| (numpy), as :meth:`t_ballistic` interpolates it."""
            if not self.ballistic:
                return np.zeros_like(cos_abs)
            theta = np.degrees(np.arccos(np.clip(cos_abs, 0.0, 1.0)))
            return np.interp(theta, [a for a, _ in self.ballistic], [t for _, t in self.ballistic])

        # -- pieces ---------------------------------------------------------------
        def t_ballistic(self, cos_abs):
            """T_b at |cos ϑ| (linear in ϑ between the table's points; 0 without a table)."""
            if not self.ballistic:
                return mi.Float(0.0)
            theta = dr.acos(dr.clip(cos_abs, 0.0, 1.0)) * (180.0 / math.pi)
            angles = self._tb_angles
            value = dr.gather(mi.Float, self._tb_values, mi.UInt32(0))  # one point: a constant
            for k in range(len(angles) - 1):  # a handful of points: piecewise-linear by selects
                a0, a1 = angles[k], angles[k + 1]
                v0 = dr.gather(mi.Float, self._tb_values, mi.UInt32(k))
                v1 = dr.gather(mi.Float, self._tb_values, mi.UInt32(k + 1))
                t = dr.clip((theta - a0) / (a1 - a0), 0.0, 1.0)
                value = dr.select(theta >= a0, dr.lerp(v0, v1, t), value)
            return value

        @staticmethod
        def _shape(term, w, axis):
            """A lobe's or streak's density (sr⁻¹) at ``w`` about ``axis`` (the straight-through or
            light direction)."""
            if term.kind == "streak":
                return L.streak(w, axis, term.axis, term.width, term.forward)
            return L.lobe(w, axis, term.g, term.eta)

        def _term_value(self, term, w, light):
            """A term's density at ``w`` for the light direction ``light`` (the model's convention)."""
            if term.kind == "lambert":
                return mi.Float(1.0 / math.pi)
            return self._shape(term, w, light if term.about == "incident" else -light)

        @staticmethod
        def _table(values, cos_abs):
            """A :data:`weave_sim.render.energy.CAP_NODES`-node table in |cos ϑ| interpolated at ``cos_abs``."""
            x = dr.clip(cos_abs, 0.0, 1.0) * (CAP_NODES - 1)
            k = mi.UInt32(dr.minimum(dr.floor(x), CAP_NODES - 2))
            t = x - mi.Float(k)
            return dr.lerp(dr.gather(mi.Float, values, k), dr.gather(mi.Float, values, k + 1), t)

        def energy_cap(self, cos_abs):
            """min(1, (1 − T_b) / (R + T)) at |cos ϑ| (:mod:`weave_sim.render.energy`): 1 for physical fits."""
            return mi.Float(1.0) if self._cap is None else self._table(self._cap, cos_abs)

        def f(self, u, v):
            """The BSSTDF f (sr⁻¹) of the pair of local directions (u, v), both orders alike
            (times :meth:`energy_cap` at both directions: symmetric, and never creating energy)."""
            value = mi.Float(0.0)
            opposite = u.z * v.z < 0
            if self.transmission:
                model = self.transmission
                front_u = u.z > 0
                light = dr.select(front_u, u, v)
                cam = dr.select(front_u, v, u)
                cos_i = dr.clip(light.z, 1e-6, 1.0)
                total = mi.Float(0.0)
                for term in model.terms:
                    total += term.weight_at(cos_i) * self._term_value(term, cam, light)
                if model.kappa != 0.0:
                    total *= dr.power(dr.clip(dr.abs(cam.z), 1e-6, 1.0), model.kappa)
                value = dr.select(opposite, total * self.scales["T"], value)
            if self.reflection:
                total = mi.Float(0.0)
                for term in self.reflection.terms:
                    total += term.weight_at(1.0) * self._term_value(term, v, u)
                value = dr.select(~opposite & (u.z * v.z > 0), total * self.scales["R"], value)
            cap = dr.minimum(self.energy_cap(dr.clip(dr.abs(u.z), 1e-6, 1.0)),
                             self.energy_cap(dr.clip(dr.abs(v.z), 1e-6, 1.0)))
            return value * cap

        def colour(self, si, wo, active=True):
            """The per-channel factor (Spectrum) of f at ``si`` towards ``wo``: the side's channel
            scale (RGB variants) times the texture of the face ``si.wi`` looks at (1 without)."""
            c = mi.Spectrum(1.0)
            if self.tint:
                one = mi.Color3f(1.0)
                t = self.tint.get("T", one)
                r = self.tint.get("R", one)
                c = dr.select(si.wi.z * wo.z < 0, t, r)
            if self.textures:
                front, back = self.textures
                c = c * dr.select(si.wi.z > 0, front.eval(si, active), back.eval(si, active))
            return c

        def _choices(self, ctx, u):
            """[(probability (Float), term, side)] and the null probability, given the known direction u.

            The sides and the ballistic part are picked in proportion to what each carries at
            |cos ϑ_u| (the side's directional albedo, :mod:`weave_sim.render.energy`, and T_b), the terms of a
            side in proportion to their weights."""
            cos_u = dr.clip(dr.abs(u.z), 1e-6, 1.0)
            entries = []
            for model, flag, component in ((self.transmission, Flags.DiffuseTransmission, T_COMPONENT),
                                           (self.reflection, Flags.DiffuseReflection, R_COMPONENT)):
                if not model or not ctx.is_enabled(flag, component):
                    continue
                weights = [term.weight_at(cos_u) * mi.Float(1.0) for term in model.terms]
                total = sum(weights, mi.Float(0.0))
                share = self._table(self._albedo[model.side], cos_u) * self.scales[model.side] / \
                    dr.maximum(total, 1e-30)
                entries += [(w * share, term, model.side) for w, term in zip(weights, model.terms)]
            null = self.t_ballistic(cos_u) if self.ballistic and ctx.is_enabled(Flags.Null, NULL_COMPONENT) \
                else mi.Float(0.0)
            total = null + sum((w for w, _, _ in entries), mi.Float(0.0))
            scale = dr.select(total > 0, dr.rcp(total), 0.0)
            return [(w * scale, term, side) for w, term, side in entries], null * scale

        def _density(self, term, side, u, wo):
            """Density (sr⁻¹) with which a term's sampler, given u, proposes wo: the term's own
            density folded onto the half where its side lives (wo opposite u for transmission,
            beside u for reflection), so that no sample is wasted on the other half."""
            if term.kind == "lambert":
                return dr.select(u.z * wo.z > 0, dr.abs(wo.z) / math.pi, 0.0)
            transmission = side == "T"  # then v about u as if u were the straight-through direction; wo = -v
            v = -wo if transmission else wo
            unfolded = self._shape(term, v, u) + self._shape(term, _mirror(v), u)
            return dr.select((u.z * wo.z < 0) if transmission else (u.z * wo.z > 0), unfolded, 0.0)

        def _propose(self, term, side, u, sample):
            """A direction from a term's sampler given u (folded as in :meth:`_density`)."""
            if term.kind == "lambert":
                return L.cosine_hemisphere(sample, u.z > 0)
            if term.kind == "streak":
                v = L.sample_streak(sample, u, term.axis, term.width, term.forward)
            else:
                v = L.sample_lobe(sample, u, term.g, term.eta)
            v = _fold(v, u.z)  # onto u's side
            return -v if side == "T" else v

        def _pdf(self, choices, u, wo):
            pdf = mi.Float(0.0)
            for probability, term, side in choices:
                pdf += probability * self._density(term, side, u, wo)
            return pdf

        # -- the BSDF interface -----------------------------------------------------
        def sample(self, ctx, si, sample1, sample2, active=True):
            u = si.wi
            active = mi.Bool(active) & (u.z != 0)
            choices, p_null = self._choices(ctx, u)
            wo = -u  # the null (straight-through) direction unless a term is chosen
            component = mi.UInt32(NULL_COMPONENT)
            chosen = mi.Bool(False)
            edge = p_null
            for probability, term, side in choices:
                pick = ~chosen & (sample1 >= edge) & (sample1 < edge + probability)
                wo = dr.select(pick, self._propose(term, side, u, sample2), wo)
                component = dr.select(pick, T_COMPONENT if side == "T" else R_COMPONENT, component)
                chosen |= pick
                edge = edge + probability  # not +=: edge starts as p_null itself
            null = ~chosen & (sample1 < p_null)
            valid = active & (chosen | null)
            pdf = self._pdf(choices, u, wo)
            bs = dr.zeros(mi.BSDFSample3f)
            bs.wo = wo
            bs.eta = 1.0
            bs.sampled_component = component
            bs.sampled_type = dr.select(null, mi.UInt32(int(N_FLAGS)),
                                        dr.select(u.z * wo.z < 0, mi.UInt32(int(Flags.DiffuseTransmission)),
                                                  mi.UInt32(int(Flags.DiffuseReflection))))
            bs.pdf = dr.select(null, p_null, pdf)
            continuous = self.f(u, wo) * dr.abs(wo.z) / dr.maximum(pdf, 1e-30)
            weight = dr.select(null, self.t_ballistic(dr.abs(u.z)) / dr.maximum(p_null, 1e-30), continuous)
            valid &= dr.select(null, p_null > 0, pdf > 0)
            bs.pdf = dr.select(valid, bs.pdf, 0.0)
            value = mi.Spectrum(dr.select(valid, weight, 0.0))
            if self.tint or self.textures:  # the ballistic (null) part keeps its colour
                value = dr.select(null, value, value * self.colour(si, wo, active))
            return bs, value

        def eval(self, ctx, si, wo, active=True):
            enabled = self._enabled(ctx, si.wi, wo)
            value = mi.Spectrum(self.f(si.wi, wo) * dr.abs(wo.z))
            if self.tint or self.textures:
                value = value * self.colour(si, wo, active)
            return dr.select(mi.Bool(active) & enabled, value, 0.0)

        def pdf(self, ctx, si, wo, active=True):
            choices, _ = self._choices(ctx, si.wi)
            return dr.select(mi.Bool(active) & (si.wi.z != 0), self._pdf(choices, si.wi, wo), 0.0)

        def eval_pdf(self, ctx, si, wo, active=True):
            return self.eval(ctx, si, wo, active), self.pdf(ctx, si, wo, active)

        def eval_null_transmission(self, si, active=True):
            return mi.Spectrum(dr.select(mi.Bool(active), self.t_ballistic(dr.abs(si.wi.z)), 0.0))

        def eval_diffuse_reflectance(self, si, active=True):
            """The surface's colour for the ``aov`` integrator's ``albedo`` (a denoiser's guide,
            :mod:`weave_sim.render.denoise`): what the sheet scatters of light from ``si.wi``, R + T
            (the sides' azimuth-mean directional albedo at |cos ϑ_i|, energy-capped), each side times
            its colour; clipped to [0, 1]. Without it Mitsuba's default gives 0, and a curtain seen
            from the room, lit only by what it transmits, would be black in the albedo buffer."""
            cos_abs = dr.clip(dr.abs(si.wi.z), 1e-6, 1.0)
            side_z = dr.select(si.wi.z >= 0, 1.0, -1.0)
            towards = {"T": mi.Vector3f(0.0, 0.0, -side_z), "R": mi.Vector3f(0.0, 0.0, side_z)}
            value = mi.Spectrum(0.0)
            for side, table in self._albedo.items():
                value += self._table(table, cos_abs) * self.colour(si, towards[side], active)
            value = dr.clip(value * self.energy_cap(cos_abs), 0.0, 1.0)
            return dr.select(mi.Bool(active), value, 0.0)

        def _enabled(self, ctx, u, wo):
            opposite = u.z * wo.z < 0
            t_on = ctx.is_enabled(Flags.DiffuseTransmission, T_COMPONENT)
            r_on = ctx.is_enabled(Flags.DiffuseReflection, R_COMPONENT)
            return dr.select(opposite, mi.Bool(t_on), mi.Bool(r_on))

        def traverse(self, callback):
            callback.put("transmission_scale", self.scales["T"], mi.ParamFlags.Differentiable)
            callback.put("reflection_scale", self.scales["R"], mi.ParamFlags.Differentiable)

        def parameters_changed(self, keys):
            pass

        def to_string(self):
            names = [m.name for m in (self.transmission, self.reflection) if m]
            return f"WeaveBSSTDF[{', '.join(names) or 'empty'}, ballistic points {len(self.ballistic)}]"

    return WeaveBSSTDF
