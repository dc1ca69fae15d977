"""Behaviour class of a uniaxial stress-strain curve, in the vocabulary of Chan et al. (2022).

The paper (Sec. 2.6, Fig. 6, Table 2) sorts frozen-PFS compression tests into: brittle failure
(``brittle``), brittle failure just after the yield point (``brittle_after_yield``), ductile behaviour
with strain hardening (``ductile_hardening``) and dilatant behaviour with strain softening
(``softening_dilatant``, slight or vast). It gives no numbers; the rules below make the words
reproducible. Conventions: axial strain and stress positive in compression, stress in Pa, lateral
strain = radial strain, positive when the specimen expands.

Quantities
----------
- Peak: the maximum stress ``peak`` (first one if repeated) at strain ``eps_peak``.
- Failure: the first point after the peak with stress < (1 - FAILURE_DROP) * peak; ``failed`` if it
  exists. ``failure_strain_span`` = its strain - eps_peak. FAILURE_DROP = 0.2.
- Elastic line: least-squares fit sigma = E (eps - eps0) through the pre-peak points with
  0.1 peak <= sigma <= 0.5 peak (ELASTIC_WINDOW); with fewer than 3 such points, through all points up to
  and including the peak. ``youngs_modulus``, if given, fixes E and only eps0 is fitted. eps0 is the
  seating of the punch (a toe at the start of the curve), so it must not count as plastic strain.
- ``plastic_strain_at_peak`` = eps_peak - (eps0 + peak / E): how far the peak lies beyond the
  elastic line. ``yield_knee``: plastic_strain_at_peak >= KNEE_RATIO * peak / E, KNEE_RATIO = 0.5.
- Sharp failure: failed and failure_strain_span <= SHARP_SPAN * peak / E, SHARP_SPAN = 0.5 (a fifth
  of the peak is lost within half the elastic strain of the peak).

Decision tree
-------------
1. failed and sharp      -> ``brittle_after_yield`` if yield_knee else ``brittle``
2. failed, not sharp     -> ``softening_dilatant`` (gradual loss of strength: vast softening)
3. not failed:
   last stress >= (1 - PLATEAU_DROP) * peak, PLATEAU_DROP = 0.05  -> ``ductile_hardening``
   (hardening or a plateau to the end of the test)
   else (softening by less than FAILURE_DROP)                     -> ``softening_dilatant``

Distance to a class (for calibrations)
--------------------------------------
:func:`class_distance` grades a miss: 0 in the class, else the sum of the relative violations of the
conditions of the decision tree that lead to the nearest wanted class, in [CLASS_DISTANCE_FLOOR, 1]:
the 20 % drop (post_peak_drop against FAILURE_DROP, relative to it), the sharpness (failure span over
the elastic strain of the peak against SHARP_SPAN, relative to it), the knee (plastic strain at the
peak over the elastic strain against KNEE_RATIO, relative to it) and the plateau (last stress over the
peak against 1 - PLATEAU_DROP, relative to PLATEAU_DROP). A brittle curve wanted softening is the
nearer to it the more gradually it fails; a class miss that a constant would weigh alike (a calibration
then has nothing to climb) is graded by how far the curve is from the wanted class.

Dilatancy (reported, not used to classify)
------------------------------------------
Volumetric strain, extension positive: eps_v = 2 eps_lat - eps_axial, taken at the failure point if
failed, else at the last point; if the lateral strain is NaN there, the last finite lateral value at or
before that point is used (with the axial strain of the same point). ``dilatant`` = eps_v > 0; both
are None without lateral data. A DEM packing is always somewhat dilatant, so the sign does not choose
the class; "dilatant" in the label is the paper's word for the softening class.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = [
    "BEHAVIOURS",
    "classify",
    "class_distance",
    "FAILURE_DROP",
    "KNEE_RATIO",
    "SHARP_SPAN",
    "PLATEAU_DROP",
    "ELASTIC_WINDOW",
]

BEHAVIOURS = ("brittle", "brittle_after_yield", "ductile_hardening", "softening_dilatant")

FAILURE_DROP = 0.2  # failed once the stress falls below 80 % of the peak after it
KNEE_RATIO = 0.5  # knee: plastic strain at the peak >= half the elastic strain of the peak
SHARP_SPAN = 0.5  # sharp: the 20 % drop happens within half the elastic strain of the peak
PLATEAU_DROP = 0.05  # unfailed curve ending within 5 % of the peak counts as hardening/plateau
ELASTIC_WINDOW = (0.1, 0.5)  # stress range (fractions of the peak) of the elastic fit
CLASS_DISTANCE_FLOOR = 0.05  # the least a wrong class costs (a curve on a boundary of the tree)


def _curve(name, value, n=None):
    a = np.asarray(value, dtype=float)
    if a.ndim != 1:
        raise ValueError(f"{name}: expected a 1-D array, got shape {a.shape}")
    if n is not None and len(a) != n:
        raise ValueError(f"{name}: expected {n} values (the length of strain), got {len(a)}")
    return a


def _elastic_line(eps, sig, ipk, peak, youngs_modulus):
    """(E, eps0) of the elastic line sigma = E (eps - eps0)."""
    lo, hi = ELASTIC_WINDOW[0] * peak, ELASTIC_WINDOW[1] * peak
    sel = np.flatnonzero((sig[:ipk] >= lo) & (sig[:ipk] <= hi))
    if len(sel) < 3:
        sel = np.arange(ipk + 1)
    e, s = eps[sel], sig[sel]
    if youngs_modulus is not None:
        E = youngs_modulus
    else:
        de = e - e.mean()
        if len(sel) < 2 or not np.any(de != 0):
            raise ValueError(
                "stress: expected a loading branch of at least 2 points with different strains before "
                "the peak to fit the elastic line (or pass youngs_modulus)"
            )
        E = float(de @ (s - s.mean()) / (de @ de))
        if E <= 0:
            raise ValueError(f"stress: expected stress rising with strain before the peak, fitted slope {E:.3g} Pa")
    return E, float(np.mean(e - s / E))  # least-squares intercept for a fixed slope


def classify(strain, stress, lateral_strain=None, youngs_modulus=None) -> dict:
    """Behaviour class and the numbers behind it for one stress-strain curve (see module docstring)."""
    eps = _curve("strain", strain)
    sig = _curve("stress", stress, len(eps))
    if len(eps) < 3:
        raise ValueError(f"strain: expected at least 3 points, got {len(eps)}")
    if not np.all(np.isfinite(eps)):
        raise ValueError("strain: expected finite values, got NaN or inf")
    if not np.all(np.isfinite(sig)):
        raise ValueError("stress: expected finite values, got NaN or inf")
    if youngs_modulus is not None:
        try:
            youngs_modulus = float(youngs_modulus)
        except (TypeError, ValueError):
            raise ValueError(f"youngs_modulus: expected a positive number in Pa, got {youngs_modulus!r}") from None
        if not (math.isfinite(youngs_modulus) and youngs_modulus > 0):
            raise ValueError(f"youngs_modulus: expected a positive number in Pa, got {youngs_modulus!r}")
    lat = None if lateral_strain is None else _curve("lateral_strain", lateral_strain, len(eps))

    ipk = int(np.argmax(sig))
    peak = float(sig[ipk])
    if peak <= 0:
        raise ValueError(f"stress: expected a positive peak (compression positive), got max {peak!r} Pa")
    eps_pk = float(eps[ipk])
    after = sig[ipk + 1 :]
    post_peak_drop = float((peak - after.min()) / peak) if len(after) else 0.0
    below = np.flatnonzero(after < (1 - FAILURE_DROP) * peak)
    failed = len(below) > 0
    i_fail = ipk + 1 + int(below[0]) if failed else None
    span = float(eps[i_fail] - eps_pk) if failed else None

    E, eps0 = _elastic_line(eps, sig, ipk, peak, youngs_modulus)
    eps_el = peak / E
    plastic = eps_pk - (eps0 + eps_el)
    knee = plastic >= KNEE_RATIO * eps_el
    knee_txt = f"plastic strain at peak {plastic:.3g} {'>=' if knee else '<'} {KNEE_RATIO} x peak/E = {KNEE_RATIO * eps_el:.3g}"

    if failed:
        sharp = span <= SHARP_SPAN * eps_el
        span_txt = f"stress fell below {1 - FAILURE_DROP:g} x peak within strain {span:.3g}"
        if sharp:
            behaviour = "brittle_after_yield" if knee else "brittle"
            rule = f"sharp failure: {span_txt} <= {SHARP_SPAN} x peak/E = {SHARP_SPAN * eps_el:.3g}; {knee_txt}."
        else:
            behaviour = "softening_dilatant"
            rule = f"gradual failure: {span_txt} > {SHARP_SPAN} x peak/E = {SHARP_SPAN * eps_el:.3g}."
    else:
        ratio = float(sig[-1] / peak)
        if ratio >= 1 - PLATEAU_DROP:
            behaviour = "ductile_hardening"
            rule = f"no failure, last stress {ratio:.3g} x peak >= {1 - PLATEAU_DROP:g} (hardening or plateau)."
        else:
            behaviour = "softening_dilatant"
            rule = (
                f"no failure, last stress {ratio:.3g} x peak < {1 - PLATEAU_DROP:g} "
                f"(softening by {1 - ratio:.3g} < {FAILURE_DROP})."
            )

    vol = dilatant = None
    if lat is not None:
        i_eval = i_fail if failed else len(eps) - 1
        finite = np.flatnonzero(np.isfinite(lat[: i_eval + 1]))
        if len(finite):
            k = int(finite[-1])
            vol = float(2 * lat[k] - eps[k])
            dilatant = bool(vol > 0)

    return {
        "behaviour": behaviour,
        "failed": bool(failed),
        "peak_stress_Pa": peak,
        "peak_strain": eps_pk,
        "breakage_stress_Pa": peak if failed else None,
        "breakage_strain": eps_pk if failed else None,
        "post_peak_drop": post_peak_drop,
        "failure_strain_span": span,
        "yield_knee": bool(knee),
        "plastic_strain_at_peak": float(plastic),
        "elastic_strain_at_peak": float(eps_el),
        "last_to_peak": float(sig[-1] / peak),
        "dilatant": dilatant,
        "volumetric_strain": vol,
        "rule": rule,
    }


def _beyond(x: float, limit: float, scale: float, below: bool) -> float:
    """How far x lies on the wrong side of `limit`, over `scale` (0 on the right side): the right side is
    x <= limit with below, x > limit without."""
    return max(0.0, (x - limit) if below else (limit - x)) / scale


def _distance_to(judged: dict, cls: str) -> float:
    drop = judged["post_peak_drop"]
    el = judged["elastic_strain_at_peak"]
    knee = judged["plastic_strain_at_peak"] / el
    to_fail = _beyond(drop, FAILURE_DROP, FAILURE_DROP, below=False)  # a drop of more than 20 % is missing
    to_hold = _beyond(drop, FAILURE_DROP, FAILURE_DROP, below=True)  # the drop is more than 20 %
    span = judged["failure_strain_span"]
    s = span / el if span is not None else None
    if cls in ("brittle", "brittle_after_yield"):  # failed, sharp, knee or not
        d = to_fail + (_beyond(s, SHARP_SPAN, SHARP_SPAN, below=True) if s is not None else 0.0)
        return d + _beyond(knee, KNEE_RATIO, KNEE_RATIO, below=(cls == "brittle"))
    if cls == "ductile_hardening":  # not failed, ending on a plateau
        return to_hold + _beyond(judged["last_to_peak"], 1 - PLATEAU_DROP, PLATEAU_DROP, below=False)
    # softening_dilatant: failed gradually, or not failed and ending below the plateau
    gradual = to_fail + (_beyond(s, SHARP_SPAN, SHARP_SPAN, below=False) if s is not None else 0.0)
    held = to_hold + _beyond(judged["last_to_peak"], 1 - PLATEAU_DROP, PLATEAU_DROP, below=True)
    return min(gradual, held)


def class_distance(judged: dict, wanted) -> float:
    """0 if the classified curve `judged` (:func:`classify`'s dict, or a summary.json with its keys) is of
    a class in `wanted`, else its distance to the nearest of them in [CLASS_DISTANCE_FLOOR, 1] (module
    docstring); 1 for a curve that was not classified."""
    wanted = (wanted,) if isinstance(wanted, str) else tuple(wanted)
    if judged.get("behaviour") in wanted:
        return 0.0
    keys = ("post_peak_drop", "elastic_strain_at_peak", "plastic_strain_at_peak", "last_to_peak")
    if judged.get("behaviour") is None or any(judged.get(k) is None for k in keys):
        return 1.0
    d = min(_distance_to(judged, c) for c in wanted)
    return min(1.0, max(CLASS_DISTANCE_FLOOR, d))
