"""Data-driven models of a motor or servo from recorded input/output data.

Every fit takes a :class:`labkit.data.Dataset` and returns a
:class:`~labkit.identify.Model` that can ``simulate(data)`` (free run from the
data's input) and ``predict(data, steps)``; linear models give their
python-control object with ``.tf()``.

=========================  ==================================================
``arx(data, na, nb, nk)``  linear ARX by least squares (discrete)
``tfest(data, poles, z)``  continuous transfer function, output error
``fit_fopdt(step)``        first order plus dead time from one step
``fit_second_order(step)`` K, ωn, ζ (and a dead time) from one step
``narx(data, ...)``        polynomial nonlinear ARX
``hammerstein_wiener``     static input map, linear output-error dynamics, static output map
``fit_rigid_axis``         grey-box axis: mass, viscous and Coulomb friction, offset
``estimate_frequency_      Welch H1 estimate and coherence (a sine sweep, a PRBS);
response(data)``           ``fit_frequency_response`` fits B(s)/A(s) to it
``gauss_newton(r, θ0)``    the hand-written nonlinear least-squares solver
``residual_test(m, data)`` whiteness / input-independence of the residuals
``fit_percent``, ``mse``,  quality measures (System Identification Toolbox
``fpe``                    definitions)
=========================  ==================================================
"""

from ._arx import ARXModel, arx
from ._base import Model, fit_percent, fpe, mse
from ._frf import FrequencyResponseEstimate, estimate_frequency_response, fit_frequency_response
from ._gauss_newton import GaussNewtonResult, fit_second_order_gn, gauss_newton
from ._hammerstein_wiener import HWModel, hammerstein_wiener
from ._narx import NARXModel, narx  # nonlinear ARX: narx.py, written separately
from ._residuals import ResidualTest, residual_test
from ._rigid_axis import RigidAxisModel, fit_rigid_axis
from ._step import StepModel, fit_fopdt, fit_second_order, step_levels, step_record
from ._tfest import TFModel, tfest

__all__ = ["fit_percent", "mse", "fpe", "Model",
           "arx", "ARXModel",
           "tfest", "TFModel",
           "fit_fopdt", "fit_second_order", "StepModel", "step_record", "step_levels",
           "gauss_newton", "GaussNewtonResult", "fit_second_order_gn",
           "residual_test", "ResidualTest",
           "narx", "NARXModel",
           "hammerstein_wiener", "HWModel",
           "estimate_frequency_response", "fit_frequency_response", "FrequencyResponseEstimate",
           "fit_rigid_axis", "RigidAxisModel"]
