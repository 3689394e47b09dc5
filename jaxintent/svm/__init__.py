"""Probabilistic linear SVM: scikit-learn's ``SVC(kernel="linear", probability=True)`` in JAX.

The estimator is libsvm's (Chang & Lin 2011, section 8): one binary C-SVM per class
pair ``(i, j)``, ``i < j`` (class ``i`` is the positive side), a Platt sigmoid per pair
fitted on 5-fold cross-validated decision values, and Wu-Lin-Weng pairwise coupling of
the pairwise probabilities into one distribution. Here every pair and every fold is one
problem of a single ``vmap``, so one compilation fits them all.

Where it departs from libsvm, and why:

* **Solver.** libsvm solves the dual by SMO to ``tol=1e-3`` on the KKT violation. Here
  the primal ``1/2 |w|^2 + C sum_i max(0, 1 - y_i (w.x_i + b))`` (intercept ``b``
  unregularised, as in libsvm's dual with its constraint ``sum_i a_i y_i = 0``) is
  solved by Newton's method on the softplus-smoothed hinge
  ``tau log(1 + exp((1 - z) / tau))``, with ``tau`` shrunk from 1 to ``tol`` as each
  level converges (continuation; Chapelle 2007 smooths the hinge the same way). The
  smoothing blurs the hinge's kink over ``tol`` in margin units, the units of libsvm's
  ``tol``. **Tolerance:** with the default ``tol=1e-3`` the hyperplane on standardised
  features is within ``3 tol`` of the exact optimum in max norm and its objective within
  ``3e-3`` relative (measured against libsvm at ``tol=1e-12``; libsvm at its default is
  within 1e-3); ``tol=1e-4`` gives ``3e-4`` for about 1.4 times the time. Newton needs
  15-30 steps of ``O(n d^2)`` whatever the class overlap, where SMO needs more passes
  the more points are bounded support vectors.
* **Folds.** libsvm permutes each pair's samples and cuts 5 unstratified folds with its
  own random generator (scikit-learn's ``random_state`` seeds it). Here one stratified
  split of the whole training set, drawn from ``key``, serves every pair: each fold holds
  every class, so a training part never lacks a class (libsvm's fallback of decision
  values +-1 is not needed), and every class needs at least ``folds`` samples.

Platt scaling (Lin, Lin & Weng 2007) and the coupling clip ``[1e-7, 1 - 1e-7]`` follow
libsvm exactly; the coupling (Wu, Lin & Weng 2004, method 2) is solved as its linear
system instead of libsvm's fixed-point iteration, which makes it exact and
differentiable. Features are standardised with the training data's mean and standard
deviation, stored in the parameters.

References:
  * C.-C. Chang, C.-J. Lin (2011). LIBSVM: a library for support vector machines. ACM TIST.
  * H.-T. Lin, C.-J. Lin, R. C. Weng (2007). A note on Platt's probabilistic outputs for
    support vector machines. Machine Learning 68.
  * T.-F. Wu, C.-J. Lin, R. C. Weng (2004). Probability estimates for multi-class
    classification by pairwise coupling. JMLR 5.
  * O. Chapelle (2007). Training a support vector machine in the primal. Neural Comput. 19.
"""

from jaxintent.svm._predict import (
    MIN_PAIRWISE_PROBABILITY,
    SVMParams,
    couple,
    decision_function,
    pairwise_matrix,
    predict,
    predict_log_proba,
)
from jaxintent.svm._solver import fit_hyperplane, fit_platt
from jaxintent.svm._train import _fit as _fit  # the jitted solve (tests count its compilations)
from jaxintent.svm._train import fit

__all__ = ["MIN_PAIRWISE_PROBABILITY", "SVMParams", "couple", "decision_function", "fit",
           "fit_hyperplane", "fit_platt", "pairwise_matrix", "predict", "predict_log_proba"]
