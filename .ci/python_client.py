"""Uses the generated client's typed models against a running server (see python-client.sh)."""
import math
import sys

from wheelopt_client import Client
from wheelopt_client.api.planning import solve, sweep
from wheelopt_client.models import (
    Goal,
    ProblemDetails,
    SolveRequest,
    SolveResponse,
    Start,
    Status,
    SweepRequest,
    SweepResponse,
    Weights,
)

client = Client(base_url=sys.argv[1], raise_on_unexpected_status=True, timeout=60.0)

# Example 1 of the paper.
example1 = SolveRequest(
    start=Start(x=7.0, y=1.0, heading=math.pi / 2),
    goal=Goal(x=-7.0, y=-1.0, heading=-math.pi / 2),
    weights=Weights(energy=20.0, time=20.0),
)
plan = solve.sync(client=client, body=example1)
assert isinstance(plan, SolveResponse), plan
assert plan.status == Status.OPTIMAL, plan.status
assert len(plan.u) == 40 and len(plan.ts) == 40 and len(plan.trajectory) == 41
assert abs(plan.trajectory[-1].x + 7.0) <= 1e-3 and 20.0 < plan.t_f < 30.0, plan.t_f
print(f"solve: {plan.status.value}, t_f = {plan.t_f:.4f} s, E = {plan.e_optimal:.4f} J")

# Example 3's sweep: the 5 × 5 grid of weights.
grid = [0.0, 5.0, 10.0, 15.0, 20.0]
example3 = SweepRequest(
    problem=SolveRequest(
        start=Start(x=0.0, y=8.0, heading=-math.pi / 2),
        goal=Goal(x=0.0, y=-8.0, heading=math.pi / 2),
    ),
    energy_weights=grid,
    time_weights=grid,
)
swept = sweep.sync(client=client, body=example3)
assert isinstance(swept, SweepResponse), swept
assert len(swept.points) == 25 and swept.summary.complete
statuses = {p.status for p in swept.points}
assert statuses <= {Status.OPTIMAL, Status.FEASIBLE}, statuses
print(f"sweep: {len(swept.points)} points, {swept.summary.statuses.optimal} optimal")

# An error, read as its problem details.
bad = SolveRequest(start=example1.start, goal=example1.goal, steps=0)
problem = solve.sync(client=client, body=bad)
assert isinstance(problem, ProblemDetails), problem
assert problem.status == 422 and any(e.field == "steps" for e in problem.errors), problem
print(f"error: {problem.status} {problem.title}: {problem.errors[0].field}")
