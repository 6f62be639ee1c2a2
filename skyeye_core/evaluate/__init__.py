"""BEV evaluation: one confusion matrix per split (bev_metrics), the IPM baseline (ipm), the paper's numbers (paper),
model loading (predictors) and the split evaluation behind ``skyeye evaluate`` (split_eval).

``skyeye evaluate``, replay, fusion and the benchmarks all score with :class:`BevMetrics`.
"""

from .bev_metrics import BevMetrics, table1_markdown
from .ipm import ipm_bev
from .split_eval import evaluate

__all__ = ["BevMetrics", "table1_markdown", "ipm_bev", "evaluate"]
