"""Test oracle: the numpy twin of the controller, the task and the evaluation loops (the package has one
implementation, the compiled kernels; the tests compare them against this)."""
