# @package experiment
# (C) the exact nominal body model (analytic h_l, h_θ): no learning error at all.
body_model: exact
