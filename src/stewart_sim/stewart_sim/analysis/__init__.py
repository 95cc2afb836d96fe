"""Analysis of a run bag: metrics, figures, field comparison, result tables and the verdict."""
