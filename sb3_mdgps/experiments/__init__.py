"""Experiments of the paper beyond Table I: the Table II ablation of sequential local policies
(paper, appendix) as trajectory-centric RL on the full state, without a global policy."""
