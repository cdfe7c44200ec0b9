"""The lab phantom's heterogeneity: a seeded toughness field and stick–slip crack advance.

Toughness field. A real phantom (a cast silicone sheet, or skin) is not
homogeneous: its fracture toughness varies over the sheet. We model it as a
stationary lognormal random field over the phantom's top face, uniform through
the thickness (a cast sheet's properties vary with the casting, over the sheet):

    R(x, y) = R₀ · exp(σ·g(x, y) − σ²/2),      σ² = ln(1 + CV²),

g a standard Gaussian random field with the Gaussian correlation

    E[g(p) g(p + r)] = exp(−|r|² / (2 ℓ²)),

so that E[R] = R₀ (``heterogeneity.mean_toughness``: the lab phantom's toughness,
fitted by ``cutctl calibrate``; the ideal, homogeneous phantom keeps
``cutting.fracture_toughness``, today's value, so that ideal stays today's world), R's
coefficient of variation is CV exactly and R > 0 everywhere; ℓ is the
*correlation length*: log-toughness at two points ℓ apart is correlated
e^(−1/2) = 0.61. ``g`` is sampled on a grid of square cells (``field_cell``)
covering the phantom: white noise N(0, 1) on a grid padded by 4 kernel widths,
convolved along x and then along y (:func:`correlate_symmetric`) with the 1-D Gaussian kernel
k(i) ∝ exp(−(i·h)² / ℓ²) (h the cell; the convolution of k with itself is
the correlation above), normalised so that Σ k² = 1 (unit variance exactly on
the grid), then cropped to the phantom. The noise comes from
``numpy.random.default_rng([seed, FIELD_STREAM])`` (a stream of its own: the
trial's seed also seeds the sensor noise): the same seed gives the same field,
bit for bit, on every machine. Between cell centres R is read bilinearly, at the
blade tip (the crack front's deepest point).

Stick–slip crack advance. A blade does not open a crack continuously: the
material ahead of the edge deforms (the edge *sticks*, elastic energy builds)
until the load reaches what the crack front can take, the crack runs and the
load drops (*slip*); Mahvash & Hayward, "Haptic rendering of cutting: a fracture
mechanics approach", Haptics-e 2 (2001), model cutting as exactly this cycle of
deformation and fracture, and needle and blade insertion force records show the
resulting saw-tooth (Mahvash & Dupont, IEEE TBME 57 (2010) 934). We model the
front's load factor m, by which the local toughness the steady fracture law
sees is multiplied (R_eff = R(x, y)·m):

- while the edge advances into virgin material, m rises in proportion to the
  advance, dm = 2a·|u_n|·(L_v/L)·dt / ℓ_k (u_n the push speed, L_v/L the
  virgin fraction of the engaged edge);
- when m reaches 1 + a (initiation) the crack runs and m drops by 2a to the
  arrest level 1 − a; the next cycle's length is ℓ_k = ℓ_s·(0.5 + u_k), u_k
  uniform on [0, 1) from the same seed, so the cycles are irregular with mean
  length ℓ_s (ASSUMPTION: a uniform spread of ±50 %).

Over a cycle m averages 1: the mean energy per unit crack area is still R, the
stick–slip redistributes it along the cut. The stick phase's work is booked as
dissipated as it is done (the steady fracture law) rather than stored in the
deformed material and released at the slip: what the blade feels while it
advances is the same, and the material never gives work back, so the model
stays passive (:mod:`cutctl.sim.tissue.cutting`, "Passivity": the proof holds
for any fracture coefficient c_R >= 0 below the cap c_max, which does not
depend on the field).

Between trials: a new sheet and a new blade (issue 20). The predecessor study cut
every trial with a new No. 10 blade, and no two sheets (or skins) are alike, so the
whole sheet's toughness is multiplied by one factor b per trial,

    b = exp(σ_b·z − σ_b²/2),   σ_b² = ln(1 + CV_b²),   z ~ N(0, 1),

z = Φ⁻¹(u_seed), u_k = frac(1/2 + k·(√5 − 1)/2) (:func:`trial_factor`: stratified over
the seeds, so that a sweep's few seeds sample the sheets evenly; seed 0 is the median
sheet): lognormal over the seeds, E[b] = 1, CV(b) = CV_b (``between_trial_cv``;
skin's between-specimen CV of strength, modulus and strain energy is 0.39–0.44, Ní
Annaidh et al. 2012). The field
above is then the field of that sheet, of mean b·R₀; the cutting model's cap and
Maxwell spring are those of the sheet's mean (constants of one trial's material).

Stored-energy relaxation: ``relaxation_time`` (when > 0) replaces the cutting model's
Maxwell time τ for the lab phantom, so that the load builds over skin's relaxation
time before the resistance reaches the steady fracture-and-friction law, and every
sawing reversal gives the stored load back through the element's spring
(:mod:`cutctl.sim.tissue.cutting`, steps 1 and 2; passive for any τ > 0).

All of these depend only on where the blade is, how far it has cut and which sheet
it cuts (the material's state), never on rho. ``[heterogeneity]`` of ``robots/tissue.toml``
holds the parameters; they apply only to a *heterogeneous* (lab) phantom, the
ideal phantom is homogeneous whatever the table says.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from statistics import NormalDist

import numpy as np

from cutctl.sim.tissue.validation import check_fields
from cutctl.spatial import FloatArray

GOLDEN_FRACTION = (math.sqrt(5.0) - 1.0) / 2.0  # step of the sheets' low-discrepancy sequence
KERNEL_WIDTHS = 4.0  # the kernel is cut (and the noise grid padded) at 4 ℓ/√2
FIELD_STREAM = 0x71551E  # second word of the field's seed: its own stream, not the sensor's
JITTER_COUNT = 4096  # cycle-length draws kept per model (cycled: ~4 m of cut at ℓ_s 1 mm)


@dataclass(frozen=True)
class HeterogeneityParameters:
    """Parameters of the lab phantom's toughness field and stick–slip (SI units).

    Attributes:
        mean_toughness: R₀, the lab phantom's mean toughness [J/m² = N/m] (fitted by
            ``cutctl calibrate``; the ideal phantom keeps ``cutting.fracture_toughness``).
        toughness_cv: CV, coefficient of variation of the toughness over the phantom [-].
        correlation_length: ℓ, correlation length of the log-toughness [m].
        field_cell: Side of the field's grid cells [m].
        stick_slip_amplitude: a, the load factor swings over [1 − a, 1 + a] [-].
        stick_slip_length: ℓ_s, mean crack advance per stick–slip cycle [m].
        between_trial_cv: CV_b, coefficient of variation of the sheet-and-blade factor
            drawn once per trial (lognormal, mean 1) [-]; 0: every trial the same sheet.
        relaxation_time: τ of the lab phantom's Maxwell element [s] (in place of
            ``cutting.relaxation_time``, which the ideal phantom keeps); 0: the same as
            the ideal's.
    """

    mean_toughness: float = field(metadata={"min": 0.0})  # [J/m^2]
    toughness_cv: float = field(metadata={"min": 0.0, "max": 3.0})  # [-]
    correlation_length: float = field(metadata={"min": 1e-4, "max": 0.1})  # [m]
    field_cell: float = field(metadata={"min": 1e-4, "max": 0.01})  # [m]
    stick_slip_amplitude: float = field(metadata={"min": 0.0, "max": 0.95})  # [-]
    stick_slip_length: float = field(metadata={"min": 1e-5, "max": 0.1})  # [m]
    between_trial_cv: float = field(default=0.0, metadata={"min": 0.0, "max": 3.0})  # [-]
    relaxation_time: float = field(default=0.0, metadata={"min": 0.0, "max": 10.0})  # [s]

    def __post_init__(self) -> None:
        check_fields(self, "heterogeneity.")


def gaussian_field(shape: tuple[int, int], correlation_cells: float,
                   rng: np.random.Generator) -> FloatArray:
    """Standard Gaussian random field with correlation exp(−r²/(2ℓ²)) on a grid.

    Args:
        shape: (nx, ny) cells.
        correlation_cells: ℓ in cells [-].
        rng: Source of the white noise.

    Returns:
        (nx, ny) field, mean 0, variance 1 at every cell, correlation
        exp(−(Δi² + Δj²)/(2ℓ²)) between cells (Δi, Δj) apart.
    """
    sigma = correlation_cells / math.sqrt(2.0)  # kernel width: k * k has width ℓ
    radius = max(1, math.ceil(KERNEL_WIDTHS * sigma))
    offsets = np.arange(-radius, radius + 1, dtype=np.float64)
    kernel = np.exp(-0.5 * (offsets / sigma) ** 2)
    kernel /= math.sqrt(float(np.sum(kernel**2)))  # unit variance per axis
    nx, ny = shape
    noise = rng.standard_normal((nx + 2 * radius, ny + 2 * radius))
    smooth = correlate_symmetric(noise, kernel, axis=0)
    smooth = correlate_symmetric(smooth, kernel, axis=1)
    return np.ascontiguousarray(smooth[radius:radius + nx, radius:radius + ny])


def correlate_symmetric(values: FloatArray, kernel: FloatArray, axis: int) -> FloatArray:
    """Correlation along ``axis`` with a symmetric odd kernel, zeros beyond the ends.

    out_i = k_0 x_i + sum_{j=r..1} k_j (x_{i-j} + x_{i+j}) (k indexed from the centre,
    the sum taken from the outermost pair in): exactly the operations, in the same order,
    of ``scipy.ndimage.correlate1d(values, kernel, axis, mode="constant")`` for a
    symmetric kernel, so the field is the same bit for bit without importing scipy.
    """
    radius = len(kernel) // 2
    x = np.moveaxis(np.asarray(values, dtype=np.float64), axis, -1)
    n = x.shape[-1]
    padded = np.zeros((*x.shape[:-1], n + 2 * radius))
    padded[..., radius:radius + n] = x
    out = padded[..., radius:radius + n] * kernel[radius]
    for j in range(radius, 0, -1):
        out += (padded[..., radius - j:radius - j + n]
                + padded[..., radius + j:radius + j + n]) * kernel[radius - j]
    return np.moveaxis(out, -1, axis)


def lognormal_sigma(cv: float) -> float:
    """σ of ln X for a lognormal X of coefficient of variation ``cv``: √(ln(1 + CV²))."""
    return math.sqrt(math.log1p(cv * cv))


def trial_factor(cv: float, seed: int) -> float:
    """The trial's sheet-and-blade factor b = exp(σ·z − σ²/2), z = Φ⁻¹(u_seed) with the
    golden-ratio sequence u_k = frac(1/2 + k·(√5 − 1)/2): lognormal over the seeds,
    E[b] = 1, CV(b) = ``cv`` (1 exactly for cv = 0).

    Stratified rather than drawn: the u_k of any run of consecutive seeds spread evenly
    over (0, 1) (a low-discrepancy sequence), so the few seeds of a sweep (2-5 a rho)
    sample the sheets' distribution evenly instead of by chance (two independent draws
    can both land in one tail: seeds 0 and 1 of ``default_rng`` gave 2.23 and 1.37, a
    population 1.8 x the mean), and seed 0, every command's default, cuts the median
    sheet, b = exp(−σ²/2)."""
    if cv <= 0.0:
        return 1.0
    sigma = lognormal_sigma(cv)
    u = (0.5 + int(seed) * GOLDEN_FRACTION) % 1.0
    z = NormalDist().inv_cdf(min(max(u, 1e-12), 1.0 - 1e-12))
    return math.exp(sigma * z - 0.5 * sigma * sigma)


class ToughnessField:
    """Seeded lognormal toughness over the phantom's top face, read bilinearly.

    Args:
        mean: R₀, mean toughness [N/m].
        params: CV, correlation length and grid cell.
        length: Phantom extent along x [m].
        width: Phantom extent along y [m].
        seed: Seed of the field (the trial's seed).
    """

    def __init__(self, mean: float, params: HeterogeneityParameters, length: float,
                 width: float, seed: int) -> None:
        self.mean = mean  # [N/m]
        self.params = params
        self.seed = int(seed)
        cell = params.field_cell
        self.cell = cell  # [m]
        self.nx = max(2, math.ceil(length / cell - 1e-9))
        self.ny = max(2, math.ceil(width / cell - 1e-9))
        rng = np.random.default_rng([self.seed, FIELD_STREAM])
        self.gaussian = gaussian_field((self.nx, self.ny), params.correlation_length / cell, rng)
        self.trial_factor = trial_factor(params.between_trial_cv, self.seed)  # [-]
        self.sheet_mean = mean * self.trial_factor  # [N/m] this trial's sheet and blade
        log_sigma = math.sqrt(math.log1p(params.toughness_cv**2))
        values = self.sheet_mean * np.exp(log_sigma * self.gaussian - 0.5 * log_sigma**2)
        self.values: FloatArray = values  # (nx, ny) [N/m], cell (i, j) centred as the kerf map's
        self.max = float(values.max())  # [N/m]
        # Cycle lengths of the stick-slip, as fractions of l_s: 0.5 + U[0, 1).
        self.jitter: list[float] = (0.5 + rng.random(JITTER_COUNT)).tolist()
        self._flat: list[float] = values.ravel().tolist()  # index i * ny + j
        self._x0 = -0.5 * length  # [m]
        self._y0 = -0.5 * width  # [m]
        self._inv_cell = 1.0 / cell  # [1/m]

    def at(self, x: float, y: float) -> float:
        """R at (x, y) [m] of the phantom frame [N/m]: bilinear between cell centres,
        clamped to the outermost centres outside them."""
        gx = (x - self._x0) * self._inv_cell - 0.5
        gy = (y - self._y0) * self._inv_cell - 0.5
        nx1, ny = self.nx - 1, self.ny
        if gx <= 0.0:
            ix, tx = 0, 0.0
        elif gx >= nx1:
            ix, tx = nx1 - 1, 1.0
        else:
            ix = int(gx)
            tx = gx - ix
        if gy <= 0.0:
            iy, ty = 0, 0.0
        elif gy >= ny - 1:
            iy, ty = ny - 2, 1.0
        else:
            iy = int(gy)
            ty = gy - iy
        store = self._flat
        k = ix * ny + iy
        low = store[k] + (store[k + 1] - store[k]) * ty
        high = store[k + ny] + (store[k + ny + 1] - store[k + ny]) * ty
        return low + (high - low) * tx
