"""The paper's experiments: the simulation study, the real-car study, their plots."""
