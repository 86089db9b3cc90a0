"""Rendering with the fitted BSSTDF: the ``weave_bsstdf`` Mitsuba plugin, curtain and swatch scenes,
and the yarn-level cloth a close-up needs (:mod:`weave_sim.render.yarn_level`, :mod:`weave_sim.render.swatch`).

Reads PARAMS.json files as any user does (:mod:`weave_sim.render.model_terms`), and a draft's tile where the
camera resolves its yarns; nothing upstream imports this package. Importing it registers the plugin for the current Mitsuba variant,
if one is set; :func:`weave_sim.render.bsdf.register` does it once a variant is chosen later.
"""

from weave_sim.render.bsdf import PLUGIN_NAME, parse_ballistic, register


def _register_if_variant_set() -> None:
    from sim.variant import prepare_llvm

    prepare_llvm()  # before Dr.Jit first loads: it must pick libLLVM >= 16
    import mitsuba as mi

    if mi.variant() is not None:
        register()


_register_if_variant_set()

__all__ = ["PLUGIN_NAME", "parse_ballistic", "register"]
