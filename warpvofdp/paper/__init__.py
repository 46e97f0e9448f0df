"""The paper's Results reproduced: its runs (``python -m warpvofdp paper``), their report, the suspension they use.

Apart from the library core: nothing below this package imports it.
"""
