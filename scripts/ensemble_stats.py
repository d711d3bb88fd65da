"""The mean over independent samples and its standard error, shared by the scripts here (the
sweeps' own statistics are `softshear sweep collect`'s; these are for the scripts' tables).

Imported as `from ensemble_stats import mean_se` by a script run from this folder (Python puts
a script's folder first on its path).
"""
import math


def mean_se(x):
    """(mean, standard error of the mean) of the samples `x`: sample variance with n - 1, over
    n; NaN for the error of one sample, and for both of none."""
    x = list(x)
    if not x:
        return float("nan"), float("nan")
    m = sum(x) / len(x)
    if len(x) < 2:
        return m, float("nan")
    return m, math.sqrt(sum((a - m) ** 2 for a in x) / (len(x) - 1) / len(x))


if __name__ == "__main__":
    # A check with a known answer: samples 1..5 have mean 3 and variance 2.5, so se = sqrt(0.5).
    m, se = mean_se([1, 2, 3, 4, 5])
    assert m == 3 and abs(se - math.sqrt(0.5)) < 1e-15, (m, se)
    assert math.isnan(mean_se([7.0])[1]) and math.isnan(mean_se([])[0])
    print("ensemble_stats: ok")
