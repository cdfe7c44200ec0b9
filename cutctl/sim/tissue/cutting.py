"""Fracture-mechanics cutting model: the blade's kinematics and the kerf give the wrench.

Geometry. The cutting edge is the segment from the tip along the blade's z
axis; its engaged part [s0, s1] is the part inside the slab
(:mod:`cutctl.sim.tissue.engagement`), of length L = s1 - s0 [m]. All loads are
distributed along the engaged edge and act at its centroid
r_c = ½ (s0 + s1) e_z (measured from the tip), whose velocity is
u = v + ω × r_c. In the blade frame u has a *push* component u_n = u·e_x
(normal to the edge, in the blade plane), a *slice* component u_t = u·e_z
(along the edge) and a *lateral* component u_l = u·e_y (normal to the blade
plane). The slice/push ratio is ξ = |u_t| / |u_n| (Atkins).

Units of the fracture term. R is the toughness, the energy to create unit area
of crack: [J/m²] = [N·m/m²] = [N/m]. An edge of length L advancing by dx
normal to itself creates the crack area L·dx [m²], which costs R·L·dx [J]; the
push force that does this work is therefore F = R·L: [N/m]·[m] = [N]. (R·L is
a force; R alone is a force per unit length of crack front.)

Fracture (Atkins, Xu & Jeronimidis, J. Mater. Sci. 39 (2004) 2761). The crack
front advances at |u_n|, so the fracture power is R·L_v·|u_n|, L_v <= L being
the *virgin* part of the engaged edge (not yet cut, see below). Atkins'
energy balance with the slice force in the ratio ξ to the push force,
P·|u_n| + Q·|u_t| = R·L_v·|u_n| with Q = ξ·P, gives

    push  P = R·L_v / (1 + ξ²),      slice  Q = R·L_v·ξ / (1 + ξ²),

i.e. a resultant R·L_v/√(1+ξ²) exactly opposing the in-plane velocity
u_p = u_n e_x + u_t e_z. Both edge sides are treated as sharp (a thin sharp
tip moving spine-first into virgin material still cuts it).

Friction of the kerf walls on the engaged blade: Coulomb μ·N plus a viscous
shear b·L·|u_p| (hydrated tissue; the velocity-dependent "modified Karnopp"
friction of Okamura, Simone & O'Leary, IEEE TBME 51 (2004) 1707, for needles),
opposing u_p. The walls clamp the blade with q = k'·t_blade per metre of edge
(both walls pushed apart by the blade thickness, k' the wall stiffness
below); a lateral load F_l adds to one wall and relieves the other, so
N = L·max(q, q/2 + |F_l|/L).

Kerf spring-damper (lateral, along e_y). The blade sits in the kerf it cut;
pushing it sideways deflects the walls: F_l = -L·(k'·δ + c'·u_l), δ the mean
lateral deflection of the engaged edge from its kerf. δ follows the blade
(dδ/dt = u_l) and relaxes as the kerf re-forms around the blade: at the rate
1/τ_creep always, and at |u_n|·(L_v/L)/ℓ_realign while cutting new material
(the new kerf is cut where the blade is). Newly engaged edge enters the
material undeflected: when L grows, δ ← δ·L_old/L_new (the spring force
k'·L·δ is unchanged, its energy k'·L·δ²/2 drops). The spring's energy is
never created: it is stored, and the relaxations dissipate it.

In-plane resistance: a Maxwell element on the force vector. The fracture and
friction resistances per metre of engaged edge are 2-vectors g_R, g_μ [N/m]
in the blade plane (components along e_x, e_z); g = g_R + g_μ and the
in-plane force is F_p = L·g. Their steady values, for a slip velocity s (the
in-plane velocity u_p, see stick/slip below), are

    g_ss = -c(s)·s,   c = c_R + c_μ  [N·s/m²],
    c_R = R·(L_v/L)·|s_n| / (|s|² + ε²),   c_μ = (μ·N/L + b·√(|s|² + ε²)) / √(|s|² + ε²),

which for |s| >> ε is the fracture and friction law above; ε
(``regularisation_speed``) makes it continuous through s = 0. Every tick:

1. *Relaxation* (first order, the configured τ): each part relaxes as a vector
   towards its steady value, g ← g_ss + (g - g_ss)·e^(-dt/τ) (exact for a
   velocity constant over the tick). The force is therefore continuous in
   direction as well as in magnitude: per tick the relaxation changes it by at
   most (1 - e^(-dt/τ))·|g_ss - g|·L, whatever the blade does. For a constant
   velocity it is exactly the first-order rise of the steady law with τ.
2. *Elastic unloading*: where the resistance points along the motion
   (g·u_p > 0, after a reversal) the element's spring gives its load back as the
   blade moves. The relaxation alone unloads it at the stiffness c/τ; the rest,
   g ← g·max(0, 1 - (K - c/τ)·dt·(g·u_p)/|g|²), makes the load along the motion
   fall at K·|u_∥| (plus the relaxation), K = c_max/τ [N/m²] being the stiffest
   spring the relaxation implies. It never passes through zero (a resistance can
   stop the blade, not throw it back). After a fast reversal the load so falls at
   the spring's rate and then builds at the relaxation's (c/τ <= K): a bend in
   the force, not a jump.
3. *Bound*: c <= c_max = (R/2 + 2·μ·q)/ε + b. R/(2ε) is the largest fracture
   slope, 2μq/ε that of friction with a wall load up to twice the clamping load;
   the cap can bind only where the wall load exceeds 2q (a lateral load over
   1.5·q = 300 N/m, 1.2 N at 3 mm deep) and |s| ≲ ε, and there widens the
   friction's regularisation.
4. *Stick/slip*: s = u_p, unless the in-plane velocity has turned by more than
   90° within one tick (u_p,k·u_p,k-1 < 0): then the last tick's resistance has
   reversed the blade (which a resistance cannot do: it can only bring the blade
   to rest), the blade sticks and s = 0: the resistance relaxes and unloads but
   does not follow the reversal. A smooth motion turns by 90° within a tick only
   where it passes through rest, where g_ss ≈ 0 anyway; a velocity that flips
   sign every tick (the 500 Hz mode of an explicit coupling) never loads it.
5. *New edge enters unstressed*: when L grows, g ← g·L_old/L_new (the load L·g is
   unchanged), as for δ.

Passivity. S = L·|g|²/(2K) + L·k'·δ²/2 [J] is the energy stored in the
element's spring and in the kerf walls, and per tick the work of the tissue on
the blade (F·u·dt, F the returned force) satisfies F·u·dt + S_k - S_k-1 <= 0
exactly: the relaxation loads the spring no faster than the blade strains it
(c <= K·τ) and dissipates, the unloading returns at most what the spring
held, the dilution and implicit Euler only lose energy. From a relaxed state the
work is therefore never above -S <= 0: the tissue never does net work on the
blade. The power can be briefly positive, where the spring gives back its load
after a reversal (at most S: 6e-5 J for 3 N at 3 mm deep). Two simpler laws fail:
relaxing only the magnitude with an instantaneous direction -u_p/√(|u_p|²+ε²) (the
previous model) is passive at every tick but flips the force with the velocity
(below); relaxing the vector towards g_ss alone lets a force built up slowly (at
a large c) be released fast: slow pushes and fast pulls gain energy.

Coupling to a simulated robot. The loop applies the force of tick k during the
tick (explicit coupling at 1 kHz). The previous law acted near rest like a
damper of slope L·(f_R + f_μ)/ε (≈ 3400 N·s/m after a stop 3 mm deep), stable only
for an effective blade mass m > slope·dt/2 ≈ 1.7 kg; the Panda's apparent mass at
the blade is 0.45 kg along the cut: the force flipped sign every tick. Here the
force answers the velocity of the tick only through one relaxation step (slope at
most α·c_max·L, α = 1 - e^(-dt/τ)) and the unloading spring (K·L); a mass m
coupled by semi-implicit Euler is stable for m > α·c_max·L·dt/(4 - 2α) (twice that
with a one-tick-late feedforward of the measured load) and m > K·L·dt²/4:
≈ 18 g, 36 g and 18 g at 3 mm deep (c_max·L = 2150 N·s/m, K·L = 7.2e4 N/m; the
kerf walls' damper needs m > c'·L·dt/2 ≈ 5 g). No force law fed with the
kinematics only can be stable under explicit coupling for every mass: the loop's
characteristic polynomial m·(z - 1)·D(z) - dt·N(z) (N/D the law linearised) has a
root that leaves the unit circle as m → 0. What holds for every mass is that the
force is continuous, changes per tick by at most the relaxation step plus the
unloading, and never follows a velocity that alternates every tick; a coupling
that is implicit in the blade's velocity needs the blade's mobility (J·M⁻¹·Jᵀ) and
belongs in the simulation loop. ``tools/tissue_stability.py`` measures the
thresholds on a point-mass blade, ``tools/tissue_sim_check.py`` runs the model in
the real closed loop.

Memory of the cut (:mod:`cutctl.sim.tissue.kerf`). The kerf map stores the
deepest depth the tip has reached per 0.25 mm cell. The material the tip is
heading into is looked up ``kerf_lookahead`` ahead of the tip along its
horizontal velocity (at the tip itself when it moves vertically); the edge
deeper than that kerf depth D is virgin: L_v = |[s0, s1] ∩ {s: d_tip - s·e_z,z > D}|.
Re-cutting an existing kerf therefore meets friction only; cutting deeper than
it meets fracture on the part of the edge below it.

Wrench. Force F = F_p + F_l e_y (phantom frame) at the centroid, so the torque
about the tip is r_c × F, and the power F·v + (r_c × F)·ω = F·u.

Approximations (deliberate, for a few µs a tick):

* the virgin length is judged from the kerf where the *tip* is heading, not
  point by point along the edge: while sawing forward, the upper edge is
  counted as virgin even where an earlier, deeper stroke already cut below it;
* tip marks count as kerf only ``kerf_commit_delay`` after they were made, so a
  blade that backs up along the kerf it cut in the last 0.2 s meets fracture
  again (the relaxation turns the resistance towards it over τ);
* a blade moving exactly along its own edge creates no crack area (Atkins'
  ξ -> ∞ limit); a vertical blade plunging straight down meets friction only.

The lab phantom (:mod:`cutctl.sim.tissue.heterogeneity`). With a
``heterogeneity`` the toughness R of the fracture law is not the constant R₀
but R(x_tip, y_tip)·m: a seeded lognormal field over the phantom (mean
``heterogeneity.mean_toughness``, the lab phantom's calibrated toughness) read at the
tip, times the crack front's stick–slip load factor m, which rises with the
advance into virgin material (|u_n|·L_v/L) from 1 − a to 1 + a and then drops
back (the crack runs). The cap c_max and the Maxwell spring K are those of the
field's mean (material constants, not functions of a seed's field): on a patch tougher than
R₀ the cap can bind at |s| ≲ 3ε, which widens the regularisation there.
(Not to be confused with step 4's stick/slip of the *blade*, a velocity reversal
within a tick.) Without one (ideal), every operation is the homogeneous model's,
bit for bit.

Performance: one call is pure Python on floats (no array allocation except
the two returned 3-vectors, made with ``np.empty`` and three stores, a third
of the cost of ``np.array``); the slab clipping and the kerf's commit test are
written out in line (the field's bilinear read is :meth:`ToughnessField.at`:
written out, it saved nothing measurable), and the diagnostics are
computed only when asked for. ``tools/tissue_bench.py`` measures it, ideal and
lab, against the reference timing it prints.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from cutctl.sim.tissue.base import BladeGeometry, BladeState, PhantomGeometry, TissueWrench
from cutctl.sim.tissue.engagement import engaged_interval
from cutctl.sim.tissue.heterogeneity import HeterogeneityParameters, ToughnessField
from cutctl.sim.tissue.kerf import KerfMap
from cutctl.sim.tissue.scalars import matrix3, vector3
from cutctl.sim.tissue.validation import check_fields

_empty = np.empty
DEFAULT_PHANTOM = PhantomGeometry()
DEFAULT_BLADE = BladeGeometry()
_POSITIVE = {"min": 0.0, "open": True}
_NON_NEGATIVE = {"min": 0.0}


@dataclass(frozen=True)
class CuttingParameters:
    """Material, contact and numerical parameters of :class:`CuttingModel` (SI units).

    The values (and their sources) live in ``robots/tissue.toml``.

    Attributes:
        fracture_toughness: R, energy per unit crack area [J/m² = N/m].
        friction_coefficient: μ, Coulomb friction of steel on the kerf walls [-].
        wall_stiffness: k', lateral stiffness of the kerf walls per metre of engaged edge
            [N/m per m = N/m²]; also sets the clamping load q = k'·t_blade [N/m].
        wall_damping: c', lateral damping of the walls per metre of engaged edge [N·s/m²].
        wall_viscosity: b, viscous wall shear per metre of engaged edge [N·s/m²].
        relaxation_time: τ, Maxwell relaxation time of the in-plane resistance [s].
        regularisation_speed: ε, speed below which the force fades to zero [m/s].
        kerf_realign_length: ℓ_realign, cut length over which the kerf re-forms around a
            laterally displaced blade [m].
        kerf_creep_time: τ_creep, lateral stress relaxation time of the walls [s].
        kerf_cell: Side of a kerf-map cell [m].
        kerf_half_width_cells: A kerf mark covers (2h+1)² cells around the tip [-].
        kerf_lookahead: How far ahead of the tip the kerf map is read [m].
        kerf_commit_delay: Delay before a tip mark counts as kerf [s].
    """

    fracture_toughness: float = field(metadata=_NON_NEGATIVE)  # [J/m^2]
    friction_coefficient: float = field(metadata=_NON_NEGATIVE)  # [-]
    wall_stiffness: float = field(metadata=_NON_NEGATIVE)  # [N/m^2]
    wall_damping: float = field(metadata=_NON_NEGATIVE)  # [N s/m^2]
    wall_viscosity: float = field(metadata=_NON_NEGATIVE)  # [N s/m^2]
    relaxation_time: float = field(metadata=_POSITIVE)  # [s]
    regularisation_speed: float = field(metadata=_POSITIVE)  # [m/s]
    kerf_realign_length: float = field(metadata=_POSITIVE)  # [m]
    kerf_creep_time: float = field(metadata=_POSITIVE)  # [s]
    kerf_cell: float = field(metadata={"min": 1e-5, "max": 0.01})  # [m]
    kerf_half_width_cells: int = field(metadata={"min": 0, "max": 20, "int": True})
    kerf_lookahead: float = field(metadata=_NON_NEGATIVE)  # [m]
    kerf_commit_delay: float = field(metadata=_NON_NEGATIVE)  # [s]

    def __post_init__(self) -> None:
        check_fields(self, "cutting.")


@dataclass(frozen=True)
class CuttingDiagnostics:
    """Internal quantities of the last :meth:`CuttingModel.wrench` call.

    Attributes:
        engaged_length: L, edge inside the slab [m].
        virgin_length: L_v, engaged edge in uncut material [m].
        kerf_depth_ahead: D, kerf depth read ahead of the tip [m].
        push_speed: u_n, centroid velocity along the blade x axis [m/s].
        slice_speed: u_t, centroid velocity along the edge (blade z) [m/s].
        lateral_speed: u_l, centroid velocity along blade y [m/s].
        fracture_per_length: |g_R|, relaxed fracture resistance per metre of edge [N/m].
        friction_per_length: |g_μ|, relaxed friction resistance per metre of edge [N/m].
        fracture_force: Magnitude of the fracture force, L·|g_R| [N].
        friction_force: Magnitude of the friction force, L·|g_μ| [N].
        lateral_force: Signed kerf force along blade y [N].
        lateral_deflection: δ [m].
        stored_energy: S = L·|g|²/(2K) + L·k'·δ²/2, energy held by the Maxwell spring
            and the kerf walls [J].
        toughness: R_eff, the toughness the fracture law used: R₀ (homogeneous), or the
            field at the tip times the stick–slip load factor [N/m].
        load_factor: m, the stick–slip load factor of the crack front (1: none) [-].
    """

    engaged_length: float
    virgin_length: float
    kerf_depth_ahead: float
    push_speed: float
    slice_speed: float
    lateral_speed: float
    fracture_per_length: float
    friction_per_length: float
    fracture_force: float
    friction_force: float
    lateral_force: float
    lateral_deflection: float
    stored_energy: float
    toughness: float
    load_factor: float

    @property
    def slice_push_ratio(self) -> float:
        """ξ = |u_t| / |u_n| (inf for pure slicing)."""
        return abs(self.slice_speed) / abs(self.push_speed) if self.push_speed else math.inf


class CuttingModel:
    """Blade–tissue wrench from fracture, kerf friction, kerf spring and relaxation.

    Args:
        params: Material and numerical parameters.
        phantom: Slab geometry.
        blade: Blade geometry (edge length, thickness).
        heterogeneity: The lab phantom's toughness field and stick–slip
            (:mod:`cutctl.sim.tissue.heterogeneity`); None: homogeneous (ideal), R = R₀.
        seed: Seed of the toughness field and of the stick–slip cycle lengths.
    """

    def __init__(self, params: CuttingParameters, phantom: PhantomGeometry = DEFAULT_PHANTOM,
                 blade: BladeGeometry = DEFAULT_BLADE,
                 heterogeneity: HeterogeneityParameters | None = None, seed: int = 0) -> None:
        self.params = params
        self.phantom = phantom
        self.blade = blade
        self.heterogeneity = heterogeneity
        self.seed = int(seed)
        self._field = (None if heterogeneity is None else
                       ToughnessField(heterogeneity.mean_toughness, heterogeneity, phantom.length,
                                      phantom.width, self.seed))
        amplitude = 0.0 if heterogeneity is None else heterogeneity.stick_slip_amplitude
        self._slip_amplitude = amplitude  # a
        self._slip_gain = (2.0 * amplitude / heterogeneity.stick_slip_length
                           if heterogeneity is not None else 0.0)  # 2a / l_s [1/m]
        self._kerf = KerfMap(phantom.length, phantom.width, params.kerf_cell,
                             params.kerf_half_width_cells, params.kerf_commit_delay)
        # Constants of the hot path, as plain floats.
        self._half_length = 0.5 * phantom.length  # [m]
        self._half_width = 0.5 * phantom.width  # [m]
        self._thickness = phantom.thickness  # [m]
        self._edge = blade.edge_length  # [m]
        # R0: the homogeneous (ideal) phantom's toughness, or the lab phantom's mean.
        # With a lab phantom: this trial's sheet-and-blade mean (R0 times the trial's
        # lognormal factor), which also sets the cap and the Maxwell spring below.
        nominal = (params.fracture_toughness if self._field is None
                   else self._field.sheet_mean)
        self._toughness = nominal  # [N/m]
        self._mu = params.friction_coefficient
        self._k = params.wall_stiffness  # [N/m^2]
        self._c = params.wall_damping  # [N s/m^2]
        self._b = params.wall_viscosity  # [N s/m^2]
        self._clamp = params.wall_stiffness * blade.thickness  # q [N/m]
        self._eps2 = params.regularisation_speed**2  # [m^2/s^2]
        # The lab phantom's own relaxation time where it has one (ideal: cutting's).
        relaxation = (heterogeneity.relaxation_time if heterogeneity is not None
                      and heterogeneity.relaxation_time > 0.0 else params.relaxation_time)
        self._tau = relaxation  # [s]
        self._creep_rate = 1.0 / params.kerf_creep_time  # [1/s]
        self._inv_realign = 1.0 / params.kerf_realign_length  # [1/m]
        self._lookahead = params.kerf_lookahead  # [m]
        # Bound of the steady damping coefficient c and the Maxwell spring K = c_max / tau.
        self._c_max = ((0.5 * nominal + 2.0 * params.friction_coefficient
                        * self._clamp) / params.regularisation_speed
                       + params.wall_viscosity)  # [N s/m^2]
        self._stiffness = self._c_max / relaxation  # K [N/m^2]
        self._alpha_dt = -1.0
        self._alpha = 0.0
        self._diag = (0.0,) * 5
        self.reset()

    @property
    def toughness_field(self) -> ToughnessField | None:
        """The lab phantom's toughness field (None: homogeneous)."""
        return self._field

    @property
    def kerf(self) -> KerfMap:
        """The kerf map (read it, e.g. ``kerf.as_array()``; reset with :meth:`reset`)."""
        return self._kerf

    def reset(self) -> None:
        """Virgin phantom: no kerf, relaxed material, blade out of contact.

        The stick–slip starts at a seeded phase of its first cycle, the same at every reset.
        """
        self._kerf.reset()
        self._release()
        self._cycle = 0  # stick-slip cycles run so far
        field = self._field
        if field is None:
            self._load = 1.0  # m
            self._cycle_gain = 0.0
        else:
            phase = field.jitter[-1] - 0.5  # U[0, 1)
            self._load = 1.0 - self._slip_amplitude * (1.0 - 2.0 * phase)
            self._cycle_gain = self._slip_gain / field.jitter[0]

    def _release(self) -> None:
        self._length = 0.0  # L of the previous tick [m]
        self._delta = 0.0  # lateral deflection [m]
        self._frac_n = self._frac_t = 0.0  # g_R (push, slice components) [N/m]
        self._fric_n = self._fric_t = 0.0  # g_mu [N/m]
        self._push = self._slide = 0.0  # u_p of the previous tick [m/s]
        self._diag = (0.0,) * 5

    def diagnostics(self) -> CuttingDiagnostics:
        """Internal quantities of the last call (all zero out of contact)."""
        length = self._length
        if length <= 0.0:
            return CuttingDiagnostics(*(0.0,) * 15)
        virgin, ahead, lateral, lateral_force, toughness = self._diag
        frac_n, frac_t, fric_n, fric_t = self._frac_n, self._frac_t, self._fric_n, self._fric_t
        g_n, g_t = frac_n + fric_n, frac_t + fric_t
        frac = math.sqrt(frac_n * frac_n + frac_t * frac_t)
        fric = math.sqrt(fric_n * fric_n + fric_t * fric_t)
        delta = self._delta
        stored = length * (0.5 * (g_n * g_n + g_t * g_t) / self._stiffness
                           + 0.5 * self._k * delta * delta)  # S [J]
        return CuttingDiagnostics(length, virgin, ahead, self._push, self._slide, lateral,
                                  frac, fric, frac * length, fric * length, lateral_force,
                                  delta, stored, toughness, self._load)

    def wrench(self, blade: BladeState, dt: float) -> TissueWrench:
        """Advance the material by ``dt`` [s] and return the wrench on the blade.

        Args:
            blade: Blade state (phantom frame) at this tick.
            dt: Time since the previous call [s] (<= 0: the material does not evolve).

        Returns:
            Force [N] and torque about the tip [N·m] in the phantom frame.
        """
        kerf = self._kerf
        time = blade.time
        if kerf.oldest <= time - kerf.commit_delay:  # KerfMap.commit's own test, in line
            kerf.commit(time)
        try:  # numpy arrays (the loop's): one tolist each, no helper calls
            px, py, pz = blade.position.tolist()
            rows = blade.rotation.tolist()
        except AttributeError:  # plain sequences
            px, py, pz = vector3(blade.position)
            rows = matrix3(blade.rotation)
        # Blade axes (columns of R_phantom_blade) in the phantom frame.
        xx, yx, zx = rows[0]
        xy, yy, zy = rows[1]
        xz, yz, zz = rows[2]
        s0, s1 = engaged_interval(px, py, pz, zx, zy, zz, self._edge, self._half_length,
                                  self._half_width, self._thickness)
        length = s1 - s0  # L [m]
        if length <= 0.0:
            if self._length > 0.0:
                self._release()
            return TissueWrench.zero()

        depth = -pz  # tip depth [m], > 0 below the surface
        if 0.0 < depth <= self._thickness and abs(px) <= self._half_length \
                and abs(py) <= self._half_width:
            kerf.mark(time, px, py, depth)

        try:
            vx, vy, vz = blade.linear_velocity.tolist()
            wx, wy, wz = blade.angular_velocity.tolist()
        except AttributeError:
            vx, vy, vz = vector3(blade.linear_velocity)
            wx, wy, wz = vector3(blade.angular_velocity)
        centroid = 0.5 * (s0 + s1)  # [m] along the edge
        rx, ry, rz = centroid * zx, centroid * zy, centroid * zz
        ux = vx + wy * rz - wz * ry  # centroid velocity u = v + w x r [m/s]
        uy = vy + wz * rx - wx * rz
        uz = vz + wx * ry - wy * rx
        push = ux * xx + uy * xy + uz * xz  # u_n
        lateral = ux * yx + uy * yy + uz * yz  # u_l
        slide = ux * zx + uy * zy + uz * zz  # u_t
        eps2 = self._eps2

        # Virgin part of the engaged edge: deeper than the kerf ahead of the tip.
        reach = self._lookahead / math.sqrt(vx * vx + vy * vy + eps2)  # [s]
        ahead = kerf.depth_at(px + vx * reach, py + vy * reach)  # D [m]
        if zz > 1e-9:
            cut_to = (depth - ahead) / zz  # edge deeper than D for s < cut_to
            virgin = min(max(cut_to, s0), s1) - s0
        elif zz < -1e-9:
            cut_to = (depth - ahead) / zz  # edge deeper than D for s > cut_to
            virgin = s1 - min(max(cut_to, s0), s1)
        else:
            virgin = length if depth > ahead else 0.0

        # Newly engaged edge enters unstressed: the loads L k' delta and L g are kept,
        # their stored energies drop.
        previous = self._length
        delta = self._delta
        frac_n, frac_t = self._frac_n, self._frac_t
        fric_n, fric_t = self._fric_n, self._fric_t
        if length > previous:
            dilute = previous / length
            delta *= dilute
            frac_n *= dilute
            frac_t *= dilute
            fric_n *= dilute
            fric_t *= dilute

        # Stick/slip: a velocity reversed within the tick sticks (slip velocity s = 0).
        if push * self._push + slide * self._slide < 0.0:
            slip_push = slip_slide = 0.0
        else:
            slip_push, slip_slide = push, slide
        self._push, self._slide = push, slide

        if dt > 0.0:
            # Kerf spring-damper: deflection delta of the engaged edge from its kerf.
            rate = self._creep_rate + abs(push) * (virgin / length) * self._inv_realign
            delta = (delta + lateral * dt) / (1.0 + rate * dt)  # implicit Euler
            if dt != self._alpha_dt:
                self._alpha_dt = dt
                self._alpha = -math.expm1(-dt / self._tau)
            alpha = self._alpha
        else:
            alpha = 0.0  # no time passes: the material does not evolve
        lateral_per_length = self._k * delta + self._c * lateral  # [N/m]
        lateral_force = -length * lateral_per_length  # F_l [N]

        # Steady damping coefficients c = c_R + c_mu of g_ss = -c(s) s, c <= c_max.
        speed = math.sqrt(slip_push * slip_push + slip_slide * slip_slide + eps2)  # [m/s]
        inv_speed = 1.0 / speed
        clamp = self._clamp
        normal = max(clamp, 0.5 * clamp + abs(lateral_per_length))  # N / L [N/m]
        field = self._field
        if field is None:
            toughness = self._toughness  # homogeneous phantom: R = R0
        else:
            # Lab phantom: the field at the tip times the crack front's load factor m,
            # which rises with the advance into virgin material and drops by 2a at the
            # initiation level 1 + a (stick-slip, cutctl.sim.tissue.heterogeneity).
            load = self._load
            if virgin > 0.0 and dt > 0.0:
                load += self._cycle_gain * abs(slip_push) * (virgin / length) * dt
                if load >= 1.0 + self._slip_amplitude:
                    load -= 2.0 * self._slip_amplitude
                    cycle = self._cycle + 1
                    self._cycle = cycle
                    jitter = field.jitter
                    self._cycle_gain = self._slip_gain / jitter[cycle % len(jitter)]
                self._load = load
            toughness = field.at(px, py) * load  # R at the tip
        c_frac = toughness * (virgin / length) * abs(slip_push) * inv_speed * inv_speed
        c_fric = (self._mu * normal + self._b * speed) * inv_speed  # [N s/m^2]
        c_sum = c_frac + c_fric
        if c_sum > self._c_max:
            cap = self._c_max / c_sum
            c_frac *= cap
            c_fric *= cap
            c_sum = self._c_max

        # Elastic unloading where the resistance pushes the blade (g.u_p > 0), at the
        # stiffness the relaxation lacks: g <- g (1 - (K - c/tau) dt g.u_p / |g|^2) >= 0.
        g_n, g_t = frac_n + fric_n, frac_t + fric_t
        along = g_n * push + g_t * slide  # g.u_p [N/s]
        if along > 0.0 and dt > 0.0:
            unload = (self._stiffness - c_sum / self._tau) * dt * along  # [N^2/m^2]
            g2 = g_n * g_n + g_t * g_t  # |g|^2 (may underflow to 0 while along > 0)
            keep = 1.0 - unload / g2 if unload < g2 else 0.0
            frac_n *= keep
            frac_t *= keep
            fric_n *= keep
            fric_t *= keep

        # Maxwell relaxation of g_R and g_mu towards their steady values.
        frac_n += alpha * (-c_frac * slip_push - frac_n)
        frac_t += alpha * (-c_frac * slip_slide - frac_t)
        fric_n += alpha * (-c_fric * slip_push - fric_n)
        fric_t += alpha * (-c_fric * slip_slide - fric_t)
        self._frac_n, self._frac_t, self._fric_n, self._fric_t = frac_n, frac_t, fric_n, fric_t
        self._delta, self._length = delta, length

        g_n, g_t = frac_n + fric_n, frac_t + fric_t  # g [N/m]
        f_push = length * g_n  # F_p along e_x [N]
        f_slide = length * g_t  # F_p along e_z [N]
        fx = xx * f_push + yx * lateral_force + zx * f_slide
        fy = xy * f_push + yy * lateral_force + zy * f_slide
        fz = xz * f_push + yz * lateral_force + zz * f_slide
        # What diagnostics() needs besides the state kept above (computed only on demand).
        self._diag = (virgin, ahead, lateral, lateral_force, toughness)
        # np.empty and three stores cost a third of np.array((fx, fy, fz)).
        force = _empty(3)
        force[0], force[1], force[2] = fx, fy, fz
        torque = _empty(3)
        torque[0], torque[1], torque[2] = ry * fz - rz * fy, rz * fx - rx * fz, rx * fy - ry * fx
        return TissueWrench(force, torque, True)
