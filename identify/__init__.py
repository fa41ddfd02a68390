"""From the evidence back to the crash: the unknowns of a reconstruction.

estimates/  first estimates from linear momentum (``crashrecon momentum``)
search/     the paper's point search (Sobol', consistency filter, Pareto, Nelder-Mead)
            and its Section 5 mass-property study
posterior/  the Bayesian posterior: likelihood, priors, the nested and emcee samplers,
            the summary
checks/     convergence diagnostics, simulation-based calibration, findings
ported/     code ported from scipy, dynesty and arviz, under their licence notices
space.py, parallel.py, checkpoint.py: the parameter space, ordered parallel tasks and
the resume store, shared by the search and the samplers.
"""
