"""swarmfield: swarm formation control with bivariate-normal potential fields."""

__version__ = "0.1.0"
