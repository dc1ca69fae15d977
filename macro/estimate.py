"""How big and how long a macro run is, before it starts (common/plan.py): elements, unknowns, frames and
an estimated wall time from the measured cost of this machine's solver."""

from __future__ import annotations

from icebond.common.plan import Plan

# s per time step and unknown (the default pipeline's shaft: 16 x 16 P2 elements, 2,178 unknowns, 155
# steps in 3.3 s on this machine); a creep run takes of the order of STEPS_GUESS steps (adaptive)
SECONDS_PER_DOF_STEP = 1.0e-5
STEPS_GUESS = 200
LIMITS = {"elements": 200_000, "frames": 2000, "seconds": 7 * 86400}


def _grid_dofs(nx: int, ny: int, order: int) -> int:
    """Unknowns of an nx x ny quadrilateral grid with 2 displacement components (P1 or P2)."""
    return 2 * (order * nx + 1) * (order * ny + 1)


def shaft_plan(model, command: str = "icebond macro shaft") -> Plan:
    elements = (
        model.radial_elements * model.angular_elements
        if model.axisymmetric_height is None
        else model.radial_elements
        * max(
            1,
            int(
                round(model.radial_elements * model.axisymmetric_height / (model.outer_radius - model.inner_radius) / 2)
            ),
        )
    )
    dofs = _grid_dofs(model.radial_elements, elements // model.radial_elements, model.order)
    return _plan(
        command,
        f"shaft a = {model.inner_radius:g} m, b = {model.outer_radius:g} m, p = {model.pressure:.4g} "
        f"Pa for {model.duration:.4g} s",
        elements,
        dofs,
        model.vtk_frames,
        model.duration,
    )


def silo_plan(model, command: str = "icebond macro run") -> Plan:
    elements = model.radial_elements * model.vertical_elements
    dofs = _grid_dofs(model.radial_elements, model.vertical_elements, model.order)
    return _plan(
        command,
        f"silo r = {model.radius:g} m, h = {model.height:g} m for {model.duration:.4g} s",
        elements,
        dofs,
        model.snapshots if model.vtk else 0,
        model.duration,
    )


def _plan(command, what, elements, dofs, frames, duration) -> Plan:
    steps = STEPS_GUESS if duration > 0 else 1
    plan = Plan(command)
    plan.add(
        f"{what}: {elements:,} elements, {dofs:,} unknowns, about {steps} implicit steps "
        f"(adaptive), {frames} ParaView frames"
    )
    plan.seconds = SECONDS_PER_DOF_STEP * dofs * steps
    plan.limit("elements", elements, LIMITS["elements"])
    plan.limit("ParaView frames", frames, LIMITS["frames"])
    plan.limit("estimated time", plan.seconds / 86400, LIMITS["seconds"] / 86400, " days")
    return plan
