"""How crashfmu checks itself: agreement between two histories (``comparison``), an
independent solve_ivp of the vehicle (``reference``), the FMU against both (``harness``) and
the coupled systems as one ODE, composed from each model's law (``monolithic``).

Its modules sit at different layers (docs/architecture.md): ``comparison`` is below the
pulse readers that report R², the harness above the FMU builds. This file imports none of
them, so that importing one does not pull in the others.
"""
