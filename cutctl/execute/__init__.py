"""The execution pipeline: plan -> IK -> checks -> executor (sim | fci) -> report."""
