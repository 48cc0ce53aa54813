"""Lighting beyond one probe: blended environments, time of day, the sun as a directional light.

- :mod:`.blend` — :func:`blend_probes` mixes two light probes with a weight (a sunny and an
  overcast sky give a hazy one); :func:`blend_irradiance` / :func:`blend_irradiance_maps` mix
  their SH coefficients / diffuse probes, which by linearity *are* the diffuse probe of the
  blend (no recomputation).
- :mod:`.timeofday` — :class:`TimeOfDay` interpolates a day of probes with capture times;
  ``at(hour)`` gives a :class:`LightingState`: the cross-faded sun-free remainder, its SH
  irradiance and **one** sun moved along its path (never two half-bright suns).
- :mod:`.sunlight` — :func:`sun_as_directional_light` gives the renderer
  ``(direction, E_sun = L_sun · Ω_sun)``; :func:`irradiance_with_sun` is the unshadowed total.

Pure numpy/scipy (no GL): the renderer and the GUI upload what these functions return.

A time slider, for example::

    day = TimeOfDay.from_scene(scene_or_folder, progress=job.progress)   # once (~0.3 s), in a job
    state = day.at(hour, clamp=True)                                     # every frame (~40 µs)
    direction, e_sun = sun_as_directional_light(state.sun)              # (3,), (3,) float32
    # uniforms: state.irradiance_sh (9, 3) float32 (remainder E_k), direction, e_sun;
    # the environment texture: state.probe_latlong (sun-free, blended on first access), or
    # state.probe_with_sun() for a background that shows the sun; or blend the cached
    # day.remainders[state.lower] and [state.upper] on the GPU with state.weight.
"""

from __future__ import annotations

from relightviewer.lighting.blend import blend_irradiance, blend_irradiance_maps, blend_probes, check_weight
from relightviewer.lighting.sunlight import irradiance_with_sun, sun_as_directional_light
from relightviewer.lighting.timeofday import (
    LightingState,
    SolarPath,
    TimeOfDay,
    fit_solar_path,
    interpolate_sun,
    paint_sun,
    read_times_file,
    slerp,
)

__all__ = [
    "blend_probes",
    "blend_irradiance",
    "blend_irradiance_maps",
    "check_weight",
    "TimeOfDay",
    "LightingState",
    "SolarPath",
    "fit_solar_path",
    "interpolate_sun",
    "slerp",
    "read_times_file",
    "paint_sun",
    "sun_as_directional_light",
    "irradiance_with_sun",
]
