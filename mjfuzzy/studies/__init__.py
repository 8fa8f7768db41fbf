"""Studies built on the loop: analytic vs MuJoCo comparison, the paper's reproduction and
its claims report."""
