"""What every number of a certificate is: proven, measured (and how) or declared.

A certificate mixes numbers pinstt proves (interval bounds over continuous time), numbers it
measures (the installed onnxruntime's kernels, an independent falsification search, point
evaluations) and numbers a person declared (the spec, the case settings). :data:`LABELS` names
each by its path in the certificate JSON, written with dots (a list of named checks by the
check's name, other lists without an index: ``checks.speed.proven``, ``tracking.e_max``); the
first pattern that matches (``fnmatch``, ``*`` spans dots) is the number's label. The certificate
carries the table, and docs/tracking-proof.md shows it.
"""

from __future__ import annotations

from collections.abc import Iterator
from fnmatch import fnmatchcase
from typing import Any

_FLOAT64_AT = "proven: the float64 network evaluated at that time (round-off ~1e-16 relative)"
_WHERE = "proven: where the smallest margin lies (its time cell, axis or time)"
_CELLS = "proven: how many time cells the proof's bisection used"
_OBSERVED = ("measured: the worst value at the points the bisection evaluated (a point value; "
             "it and the proven bound bracket the true worst case)")

#: the arm's proof (pinstt.systems.franka_proof) reports more intermediate numbers, each
#: described by its check; these label them generically (the point-mass proof needs none)
CATCH_ALL: tuple[tuple[str, str], ...] = (
    ("checks.*.detail.*", "proven: interval bounds over every time cell (see the check)"),
    ("tracking.*", "proven: interval bounds over every time cell (see the checks)"),
)

#: (pattern, label), first match wins
LABELS: tuple[tuple[str, str], ...] = (
    ("meta.*", "declared: this file's provenance (format version, the training seed)"),
    ("horizon", "declared: the spec's horizon"),
    ("L_c", "declared: tube.L_c (proven as a bound by checks.speed)"),
    ("L_r", "declared: tube.L_r (proven as a bound by checks.radius_rate)"),
    ("grid_spacing", "declared: tube.grid_spacing"),
    ("inflation", "declared: (L_c + L_r) * grid_spacing / 2, of declared values"),
    ("tolerance", "proven: the float32 model's error bound (kernels measured), or the declared "
                  "tube.float_tolerance where that is larger"),
    ("paper_condition.*", "declared: the paper's Theorem 3.3 of declared values (reported only; "
                          "no check rests on it)"),
    # the tube part
    ("checks.speed.required", "declared: tube.L_c"),
    ("checks.radius_rate.required", "declared: tube.L_r"),
    ("checks.radius_min.required", "declared: tube.r_min"),
    ("checks.*.worst.observed", _OBSERVED),
    ("checks.*.detail.cells", _CELLS),
    ("checks.stl.required", "proven: the tolerance (see tolerance)"),
    ("checks.stl.worst.upper_bound", "proven: an upper bound of the robustness at t = 0"),
    ("checks.stl.*", "proven: interval lower bounds of the robustness of every signal in the "
                     "continuous tube"),
    ("checks.start.detail.x0", "declared: system.initial_state"),
    ("checks.start.detail.*", _FLOAT64_AT),
    ("checks.start.required", "proven: r(0) less the tolerance"),
    ("checks.start.*", "proven: ||x0 - c(0)|| and its margin (float64 at t = 0)"),
    ("checks.float32.detail.declared", "declared: tube.float_tolerance"),
    ("checks.float32.detail.used", "proven or declared: the tolerance (see tolerance)"),
    ("checks.float32.required", "proven or declared: the tolerance (see tolerance)"),
    # label text fixed by the certificate format; the model is pinstt.certify.float32's
    ("checks.float32.detail.kernel_accuracy.kernels.*.modelled_accuracy.*",
     "declared: pinstt's accuracy model of the kernel (pinstt.tube.float32.FUNC_ACCURACY)"),
    ("checks.float32.detail.kernel_accuracy.kernels.*.accuracy_used.*",
     "measured: the model, widened to the measured accuracy where the kernel is less accurate"),
    ("checks.float32.detail.kernel_accuracy.kernels.*.input_range",
     "proven: an interval holding every computed input the kernel receives"),
    ("checks.float32.detail.kernel_accuracy.*",
     "measured: this onnxruntime's kernel on every float32 input of the binades meeting "
     "input_range, against a float64 reference"),
    ("checks.float32.*", "proven: interval bound of the float32 model's error over every time "
                         "cell, with the kernels' accuracy as measured"),
    ("checks.falsification.*", "measured: an independent random search (dense in-tube signals, "
                               "random times); it can refute, never prove"),
    # the tracking part
    ("checks.*.worst.t_lo", _WHERE), ("checks.*.worst.t_hi", _WHERE),
    ("checks.*.worst.axis", _WHERE), ("checks.*.worst.t", _WHERE), ("checks.*.worst.cell", _WHERE),
    ("checks.radius_positive.required", "declared: 0 (a constant of the proof)"),
    ("checks.radius_positive.detail.*", "declared: controller.agent_radius (1 or 1 / sqrt(K))"),
    ("checks.initial_velocity.detail.p_v", "declared: controller.p_v"),
    ("checks.initial_velocity.detail.e_v0", "proven: |v(0) - v_r(0)| of the declared start "
                                             "(float64 at t = 0)"),
    ("checks.initial_velocity.detail.v_r0", _FLOAT64_AT),
    ("checks.initial_velocity.*", "proven: e_max = p_v less the proven error of v_r, and the "
                                  "declared start against it"),
    ("checks.stage1_invariance.detail.kappa", "declared: controller.kappa"),
    ("checks.stage1_invariance.*", "proven: z_max, zeta and the declared start's ||z(0)|| "
                                   "(float64 at t = 0)"),
    ("checks.feas1.detail.velocity_limit", "declared: system.velocity_limit"),
    ("checks.feas1.detail.v_bar", "declared: controller.velocity_limit (or the system's)"),
    ("checks.feas1.detail.L_c", "declared: tube.L_c"), ("checks.feas1.detail.L_r",
                                                        "declared: tube.L_r"),
    ("checks.feas2.detail.w_bar", "declared: system.disturbance_bound"),
    ("checks.feas2.detail.mass_ratio", "declared: system.mass_ratio"),
    ("checks.sampled_data.detail.dt", "declared: simulation.dt"),
    ("checks.sampled_data.required", "declared: 0 (a constant of the proof)"),
    ("checks.feas1.required", "declared: system.velocity_limit (feedforward law), or proven: "
                              "||c'|| + |rho'| + ||gamma_v + error of v_r|| (paper law)"),
    ("checks.feas1.proven", "proven: the velocity bound (feedforward law), or declared: "
                            "Psi(1) v_bar (paper law)"),
    ("checks.feas2.proven", "declared: Psi(1) taubar / m_hi"),
    ("checks.feas1.detail.max_velocity_per_axis", "proven: the velocity bound per axis"),
    ("checks.feas2.detail.a_r_bar_proven", "proven: sup |dv_r,i/dt| per axis (Lemma 2)"),
    ("checks.sampled_data.detail.*", "proven: the zero-order hold's two margins"),
    ("checks.*.required", "proven or declared: what the check compares with (see its "
                          "description)"),
    ("checks.*.proven", "proven: interval bounds over every time cell of [0, t_f]"),
    ("checks.*.margin", "proven: the check's margin (negative: short by that much)"),
    ("tracking.dt", "declared: simulation.dt"),
    ("tracking.kappa", "declared: controller.kappa"),
    ("tracking.mass_ratio", "declared: system.mass_ratio"),
    ("tracking.w_bar", "declared: system.disturbance_bound"),
    ("tracking.a_r_bar_declared", "declared: controller.a_r_bar (only compared with the proven "
                                  "bound)"),
    ("tracking.cells", _CELLS),
    ("tracking.start_set.declared_start.*", "proven: the declared start (system.initial_state, "
                                            "initial_velocity) in the start set's terms "
                                            "(float64 at t = 0)"),
    ("tracking.start_set.c0", _FLOAT64_AT), ("tracking.start_set.rho0", _FLOAT64_AT),
    ("tracking.start_set.*", "proven: the start set every start of which the tracking proof "
                             "covers"),
    ("tracking.failed.*", "proven: the failed check's margin"),
    ("tracking.a_r_bar_proven", "proven: sup |dv_r,i/dt| per axis (Lemma 2)"),
    ("tracking.zeta", "proven: the bound of ||z(t)|| (Lemma 1; 1 for the paper law)"),
) + CATCH_ALL



def label_of(path: str) -> str | None:
    """The label of the number at ``path`` (dotted, see the module docstring), or None."""
    for pattern, label in LABELS:
        if fnmatchcase(path, pattern):
            return label
    return None


def number_paths(data: Any, path: str = "") -> Iterator[str]:
    """The dotted path of every number in a certificate (named checks by their name)."""
    if isinstance(data, dict):
        for key, value in data.items():
            yield from number_paths(value, f"{path}.{key}" if path else str(key))
    elif isinstance(data, list):
        for item in data:
            name = item.get("name") if isinstance(item, dict) else None
            yield from number_paths(item, f"{path}.{name}" if isinstance(name, str) else path)
    elif isinstance(data, (int, float)) and not isinstance(data, bool):
        yield path


def table() -> dict[str, str]:
    """The labels as the certificate carries them: {pattern: label}."""
    return dict(LABELS)
