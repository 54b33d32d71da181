"""Joint motor and digital drive of the arm2 robot: the drive, equations only, no FMI.

The joint model is split by concept, every module embedded in the FMU and standard
library only:

* :mod:`joint_motor_plant` — the motor of eq. (10)-(12) and its exact stepping (matrix
  exponential and closed-form zero-order holds, the sample grid);
* :mod:`joint_motor_energy` — exact energy integrals over a hold;
* :mod:`joint_motor_control` — the servo law, the reference, the saturation strategies
  and the reference governor;
* :mod:`joint_motor_limits` — the monitors of the limits and their log messages;
* :mod:`joint_motor_friction` — Coulomb friction, lead-screw losses and stiction;
* this module — :class:`JointDrive`, which steps the motor under the drive.

The servo drive (:class:`JointDrive`) is a linear state-feedback law with
integral action. While the reference is feasible it is applied as is; when it is
not (the law asks for more than ``U_max``), the drive's saturation strategy decides
(:data:`STRATEGIES`): clamping with conditional integration, clamping with
back-calculation, or trajectory regeneration, which clamps like the first while the
following error stays within its window and beyond it hands over to the reference
governor (:class:`Governor` and the FMU readme).
"""

from __future__ import annotations

import dataclasses
import math
import random
from dataclasses import dataclass, field

try:  # inside the FMU the modules are top-level
    import joint_motor_control as law
    import joint_motor_energy as energy
    import joint_motor_friction as friction
    import joint_motor_limits as limits
    import joint_motor_plant as plant
except ImportError:  # imported from the repository: modules of the fmus.joint_motor package
    from . import joint_motor_control as law
    from . import joint_motor_energy as energy
    from . import joint_motor_friction as friction
    from . import joint_motor_limits as limits
    from . import joint_motor_plant as plant


@dataclass
class JointDrive:
    """The motor with either a voltage input or a digital servo drive.

    Parameters
    ----------
    params : MotorParameters
    mode : int
        0: voltage mode, the input ``U`` is applied (eq. (15)-(19)).
        1: servo mode, a digital drive with period ``control_period`` [s] computes
        the voltage at its sample instants t0 + n·Tc and holds it (ZOH).
    u_max : float
        Saturation of the drive output [V].
    bandwidth : float
        Closed-loop pole location of the servo [rad/s].
    control_period : float
        Drive sample period Tc [s].
    theta0 : float
        Initial motor angle [rad].
    strategy : int
        What the servo does when its law asks for more than ``u_max``
        (``STRATEGIES`` of :mod:`joint_motor_control`): ``CLAMPING`` (clip, conditional
        integration), ``BACK_CALCULATION`` (clip, the integrator tracks the clipped
        output with the time constant 1/``bandwidth``) or ``REGENERATION`` (clamping
        while the following error is within ``window``, the reference governor beyond
        it).
    window : float
        Following-error window [joint unit]: a larger |q_ref − q| at a sample (as the
        encoder reads it) is monitored (``following``) and, with ``REGENERATION``,
        starts the governor.
    controller : MotorParameters, optional
        The motor as the controller believes it to be: its gains, feedforward and
        reference governor are designed on it. None (default): the plant itself.
    i_max : float
        Peak current limit of the drive [A]: the law's current command is limited to
        ±``i_max`` (inf: no limit).
    encoder_resolution : float
        Quantum of the motor angle the controller reads [rad]; 0: exact.
    current_noise : float
        Standard deviation of the current sensor's white noise at each sample [A]; 0:
        exact.
    noise_seed : int
        Seed of the current sensor's noise (bit-for-bit reproducible).
    r_th, tau_th : float
        Thermal resistance winding–ambient [K/W] and thermal time constant [s] of the
        winding (heat capacity tau_th / r_th); tau_th = 0: no thermal model.
    t_ambient, t_max : float
        Ambient temperature [K] (the winding's start and R's reference temperature) and
        the largest permissible winding temperature [K].
    alpha_r : float
        Temperature coefficient of the winding's resistance [1/K] (copper 3.93e-3);
        0: R constant.
    coulomb : FrictionParameters, optional
        The joint's Coulomb friction, lead-screw loss and stiction at the shaft
        (:mod:`joint_motor_friction`); None: none. Its viscous friction is
        ``params.B``. The controller knows neither: its model has B = 0.
    counterbalance : float
        Fraction of the load Q + τ_load [1], in [0, 1], that a balancer on the joint
        (a spring or gas-spring mechanism, its own mass neglected) carries: the motor
        and the controller see (1 − counterbalance)·(Q + τ_load).
    """

    params: plant.MotorParameters
    mode: int
    u_max: float
    bandwidth: float
    control_period: float
    theta0: float = 0.0
    t_start: float = 0.0
    strategy: int = law.REGENERATION
    window: float = math.inf
    controller: plant.MotorParameters | None = None
    i_max: float = math.inf
    encoder_resolution: float = 0.0
    current_noise: float = 0.0
    noise_seed: int = 0
    # The winding's first-order thermal model (tau_th = 0: off).
    r_th: float = math.inf
    tau_th: float = 0.0
    t_ambient: float = 298.15
    t_max: float = math.inf
    alpha_r: float = 0.0
    coulomb: friction.FrictionParameters | None = None
    counterbalance: float = 0.0
    # The normal force the joint carries [N] (an input, held over a step).
    normal_force: float = 0.0
    x: list[float] = field(default_factory=list)
    u_applied: float = 0.0
    integral: float = 0.0
    samples_done: int = 0
    now: float = 0.0
    # Instant [s] and armature current [A] of the last sample (for jerk()).
    sample_time: float = 0.0
    sample_current: float = 0.0
    # Running peaks over every sample instant and hold end: |U| [V], |i| [A], |U·i| [W].
    peak_voltage: float = 0.0
    peak_current: float = 0.0
    peak_power: float = 0.0
    # Exact integrals over every hold so far (joint_motor_energy): ∫U·i [J], ∫i² [A²·s],
    # ∫i·ω [A·rad], ∫(Q + τ_load)·ω [J]; and the energy stored at the start [J].
    energy_in: float = 0.0
    energy_i2: float = 0.0
    energy_iw: float = 0.0
    energy_load: float = 0.0
    energy_copper: float = 0.0  # Σ R·∫i² over the holds, R the winding's at the time [J]
    # Friction loss [J]: Coulomb torque times the angle turned, B·∫ω², and the kinetic
    # energy of a joint that passed through rest between two samples.
    energy_friction: float = 0.0
    stored_start: float = 0.0
    temperature: float = math.nan  # winding temperature [K] (ambient at the start)
    resistance_updates: int = 0
    # The load inertia the drive carries at its shaft beyond params.P [kg·m²] (k² times
    # the joint's load inertia, an input; carry()), and how often it changed.
    load_inertia: float = 0.0
    inertia_updates: int = 0

    # The governor hands back to the external reference when doing so changes the
    # voltage by at most this fraction of U_max (a bumpless transfer).
    HANDOVER_FRACTION = 0.01
    # The plant's resistance follows the winding temperature in steps of this fraction
    # (1e-3 is 0.25 K of copper): each step costs the holds anew (about 1 ms).
    RESISTANCE_STEP = 1e-3
    # carry() takes a new load inertia when it differs from the one carried by more than
    # this fraction of the shaft's inertia (1e-6: 2e-7 N.m at the arm2 rotation's 0.36
    # rad/s2), so that a servo's position noise on the pose (1e-7 m) recomputes nothing.
    INERTIA_STEP = 1e-6

    def __post_init__(self) -> None:
        if self.strategy not in law.STRATEGIES:
            raise ValueError(f"saturation strategy {self.strategy!r} is not one of "
                             f"{sorted(law.STRATEGIES)}")
        if not 0.0 <= self.counterbalance <= 1.0:
            raise ValueError(f"counterbalance = {self.counterbalance!r} must be in [0, 1]")
        self.grid = plant.SampleGrid(self.t_start, self.control_period)
        # Friction: stick/slip state if there is Coulomb friction; any friction (also
        # viscous alone) takes the stepping path that accounts for it.
        active = self.coulomb is not None and self.coulomb.active
        self.stick = friction.StickSlip(self.coulomb) if active else None
        self.frictional = active or self.params.B > 0.0
        # The motor's own inertia, to which carry() adds the load's.
        self.motor_inertia = self.params.P
        self.load_inertia = 0.0
        self._make_steppers()
        # The controller's model of the motor: its design and its virtual motor. It
        # models no friction.
        model = self.params if self.controller is None else self.controller
        if model.B:
            model = dataclasses.replace(model, B=0.0)
        self.model_motor_inertia = model.P
        self.governor = law.Governor(
            law.GovernorDesign.for_drive(model, self.bandwidth, self.u_max, self.i_max),
            model)
        self._design(model)
        # Sensors: the encoder's quantum and the current sensor's noise.
        self.perfect_sensors = self.encoder_resolution == 0.0 and self.current_noise == 0.0
        self.noise = random.Random(self.noise_seed) if self.current_noise > 0.0 else None
        self.measured = (self.theta0, 0.0)  # (θ [rad], i [A]) as read at the last sample
        self.monitor = limits.SaturationMonitor()  # the applied voltage at ±U_max
        self.regeneration = limits.SaturationMonitor()  # the governor in charge
        self.following = limits.SaturationMonitor()  # |q_ref − q| beyond the window
        self.current_limit = limits.SaturationMonitor()  # the current command at ±I_max
        self.overcurrent = limits.SaturationMonitor()  # |i| beyond I_max at a sample
        self.x = [self.theta0, 0.0, 0.0]
        self.now = self.t_start
        self.sample_time = self.t_start
        self.stored_start = self.stored_energy()
        # Thermal model: heat capacity [J/K], the resistance at ambient [Ω], the last
        # hold's decay and heat gain (per duration), the monitor of T_max.
        self.thermal = self.tau_th > 0.0
        self.heat_capacity = self.tau_th / self.r_th if self.thermal else math.inf
        self.r_ambient = self.params.R
        self.temperature = self.t_ambient
        self._thermal_key: float | None = None
        self._thermal_coefficients = (1.0, 0.0)
        self.hot = limits.SaturationMonitor()  # the winding beyond T_max

    def _design(self, model: plant.MotorParameters) -> None:
        """The controller designed on ``model``, the motor as it believes it to be:
        gains, the law's loop gains, its virtual motor's stepper and model."""
        self.model = model
        self.model_stepper = self.stepper if model == self.params else \
            plant.ExactStepper(model, self.grid)
        self.gains = law.DriveGains.pole_placement(model, self.bandwidth)
        self.governor.params = model
        # The law as a current loop (equivalent to it): U = Ki (i_c − i) + R i_c + K_a ω
        # + L P j/K_M with the current command i_c = i_ff + (Kθ eθ + (Kω + K_a) eω
        # + KI z)/(Ki + R). The current limit bounds i_c (no loop gain, no limit).
        g = self.gains
        self.loop_gain = g.k_current + model.R  # [V/A]
        self.speed_gain = g.k_omega + model.K_a  # [V·s/rad]
        self.limits_current = self.i_max < math.inf and self.loop_gain > 0.0
        # Back-calculation: the integrator state moves by (clipped − requested)/KI per
        # tracking time 1/bandwidth (the loop's own time scale); no KI, no tracking.
        k_integral = g.k_integral
        self.back_gain = self.bandwidth / k_integral if k_integral > 0.0 else 0.0

    def carry(self, load_inertia: float) -> None:
        """Carry the load inertia ``load_inertia`` [kg·m²] at the shaft from now on:
        the plant's inertia becomes the motor's own plus it, and so does the
        controller's model (a drive that knows its load's pose: the gains, feedforward
        and virtual motor are designed on the inertia it carries).

        The speed is kept, so the stored energy ½Pω² changes by ½ΔP ω² at the instant:
        booked as work on the load (taken from ``energy_load``), the continuous balance
        d(½Pω²)/dt = (K_M i − load)ω − ½P'ω² of a varying inertia, whose −½P'ω² the
        load's Coriolis torque P'ω (in ``load``) makes up. An unchanged value costs
        nothing (within :data:`INERTIA_STEP`); a changed one computes the holds anew
        (about 0.4 ms, whole periods in closed form from then on).
        """
        if abs(load_inertia - self.load_inertia) <= self.INERTIA_STEP * self.params.P:
            return
        total = self.motor_inertia + load_inertia
        omega = self.x[1]
        self.energy_load -= 0.5 * (total - self.params.P) * omega * omega
        believed = self.model_motor_inertia + load_inertia
        model_is_plant = self.model == dataclasses.replace(self.params, B=0.0)
        self.params = dataclasses.replace(self.params, P=total)
        self.load_inertia = load_inertia
        self.inertia_updates += 1
        self._make_steppers()
        model = dataclasses.replace(self.model, P=believed)
        if model_is_plant and self.params.B == 0.0:
            model = self.params  # the same object: the virtual motor shares the holds
        self._design(model)

    def _make_steppers(self) -> None:
        """The exact steppers of the motor and, with Coulomb friction, of the motor held
        by stiction (ω = 0, a fixed angle: the winding alone, i.e. K_M = 0 and no
        load). Once the load inertia has changed, whole periods are stepped in closed
        form too (:class:`joint_motor_plant.ExactStepper`)."""
        closed = self.inertia_updates > 0
        self.stepper = plant.ExactStepper(self.params, self.grid, energy.energy_forms,
                                          closed_periods=closed)
        if self.stick is not None:
            held = dataclasses.replace(self.params, K_M=0.0, B=0.0)
            self.held_stepper = plant.ExactStepper(held, self.grid, energy.energy_forms,
                                                   closed_periods=closed)

    def balanced(self, tau_load: float) -> float:
        """The load τ_load [N·m] as the motor sees it, the balancer's part taken off:
        (1 − counterbalance)(Q + τ_load) − Q."""
        if not self.counterbalance:
            return tau_load
        q_load = self.params.Q
        return (1.0 - self.counterbalance) * (q_load + tau_load) - q_load

    def measure(self) -> tuple[float, float]:
        """Read the sensors at a sample: the motor angle through the encoder [rad] and
        the current through its noisy sensor [A]; kept in ``measured`` for the law.
        One noise draw per call, so call it once per sample."""
        theta, _, current = self.x
        resolution = self.encoder_resolution
        if resolution > 0.0:
            theta = round(theta / resolution) * resolution
        if self.noise is not None:
            current += self.noise.gauss(0.0, self.current_noise)
        self.measured = (theta, current)
        return self.measured

    def _peaks(self, voltage: float, current: float) -> None:
        """Take |voltage| [V], |current| [A] and their product [W] into the peaks."""
        voltage, current = abs(voltage), abs(current)
        if voltage > self.peak_voltage:
            self.peak_voltage = voltage
        if current > self.peak_current:
            self.peak_current = current
        if voltage * current > self.peak_power:
            self.peak_power = voltage * current

    def hold_at_rest(self, tau_load: float) -> None:
        """Start in static equilibrium: the current that balances Q + τ_load [N·m].

        A servo drive is enabled and holding its joint before the motion starts, so
        the armature already carries the holding current (and the matching voltage).
        """
        p = self.params
        tau_load = self.balanced(tau_load)
        self.x[1] = 0.0
        self.x[2] = (p.Q + tau_load) / p.K_M
        self.u_applied = min(max(p.R * self.x[2], -self.u_max), self.u_max)
        self._peaks(self.u_applied, self.x[2])
        self.stored_start = self.stored_energy()

    # -- outputs -----------------------------------------------------------------
    def acceleration(self, tau_load: float, inertia: float | None = None) -> float:
        """Motor acceleration dω/dt [rad/s²] for the current state (0 while stiction
        holds the joint), with the shaft inertia ``inertia`` [kg·m²] (default: the one
        carried over the last hold)."""
        p = self.params
        resisting = p.Q + self.balanced(tau_load)
        if self.frictional:
            if self.stick is not None and self.stick.stuck:
                return 0.0
            resisting += p.B * self.x[1] + (self.stick.torque if self.stick else 0.0)
        return (p.K_M * self.x[2] - resisting) / (p.P if inertia is None else inertia)

    def jerk(self, tau_rate: float, tau_load: float = 0.0, inertia: float | None = None,
             inertia_rate: float = 0.0) -> float:
        """Motor jerk dα/dt [rad/s³] at the present state, for a model that extrapolates
        the motion over the next communication step.

        α = (K_M i − Q − τ_load)/P, so dα/dt = (K_M di/dt − dτ_load/dt)/P. In voltage
        mode di/dt = (U − R i − K_a ω)/L with the voltage applied over the last step (a
        state: the jerk depends on no input but ``tau_rate``). In servo mode the voltage
        jumps at every sample, so di/dt is a sawtooth at the control rate and its value
        on either side of a sample is off the mean slope by half a tooth; the drive
        gives instead the mean of di/dt since its last sample,
        (i − i_sample)/(t − t_sample): over the control period that ends at a
        communication point on the grid, the slope of the acceleration without its
        ripple (lagging by Tc/2). Before the first sample: the instantaneous value with
        the holding voltage. With viscous friction the load ``tau_load`` [N·m] enters
        through d(B·ω)/dt = B·α. With a varying shaft inertia P(t) (``inertia``, default
        the one carried, and ``inertia_rate`` [kg·m²/s]) dα/dt gains −P'α/P.
        """
        p = self.params
        if self.stick is not None and self.stick.stuck:
            return 0.0
        if self.counterbalance:
            tau_rate *= 1.0 - self.counterbalance
        elapsed = self.now - self.sample_time
        if self.mode == 1 and elapsed > 1e-9 * self.control_period:
            di_dt = (self.x[2] - self.sample_current) / elapsed
        else:
            di_dt = (self.u_applied - p.R * self.x[2] - p.K_a * self.x[1]) / p.L
        total = p.P if inertia is None else inertia
        alpha = self.acceleration(tau_load, total) if p.B or inertia_rate else 0.0
        viscous = p.B * alpha  # d(B ω)/dt
        return (p.K_M * di_dt - tau_rate - viscous - inertia_rate * alpha) / total

    def stored_energy(self) -> float:
        """Energy stored in the inductance and the moving inertia, ½L i² + ½P ω² [J]."""
        p, (_, omega, current) = self.params, self.x
        return 0.5 * p.L * current * current + 0.5 * p.P * omega * omega

    def energies(self) -> tuple[float, float, float, float, float]:
        """The energy account so far [J]: (electrical energy drawn ∫U·i, copper loss
        ∫R·i², conversion loss ∫(K_a − K_M)·i·ω, mechanical work on the load
        ∫(Q + τ_load)·ω, the balance residual). The residual is the electrical energy
        less the other three, the friction loss (``energy_friction``) and the change of
        :meth:`stored_energy`: 0 but for rounding, as both motor equations multiplied by
        their flows integrate to it."""
        return (self.energy_in, self.energy_copper, self.conversion_loss(),
                self.energy_load, self.energy_residual())

    def conversion_loss(self) -> float:
        """∫(K_a − K_M)·i·ω dt so far [J]: 0 for a passive motor, negative for one that
        makes energy."""
        return (self.params.K_a - self.params.K_M) * self.energy_iw

    def energy_residual(self) -> float:
        """The balance of :meth:`energies` [J]: 0 but for rounding."""
        return (self.energy_in - self.energy_copper - self.conversion_loss()
                - self.energy_load - self.energy_friction
                - (self.stored_energy() - self.stored_start))

    def friction_torque(self) -> float:
        """Friction torque at the shaft now [N·m], opposing the motion: the Coulomb
        torque held over the control period plus B·ω (0 while stuck: static friction
        then balances whatever the motor exerts, K_M·i − l)."""
        coulomb = self.stick.torque if self.stick is not None else 0.0
        return coulomb + self.params.B * self.x[1]

    def _account(self, x: list[float], voltage: float, load: float, rate: float, acc: float,
                 h: float) -> None:
        """Add the energy integrals of a hold of ``h`` s (> 0) from state ``x``."""
        self._book(h, *self.stepper.energy(h).evaluate(x[1], x[2], voltage, load, rate, acc))

    def _book(self, h: float, el: float, i2: float, iw: float, lw: float) -> None:
        """Add one hold's integrals (∫U·i [J], ∫i² [A²·s], ∫i·ω [A·rad], work on the load
        [J]) to the account, and its copper loss to the winding's temperature."""
        self.energy_in += el
        self.energy_i2 += i2
        self.energy_iw += iw
        self.energy_load += lw
        heat = self.params.R * i2
        self.energy_copper += heat
        if self.thermal:
            decay, gain = self.thermal_hold(h)
            self.temperature = self.t_ambient + (self.temperature - self.t_ambient) * decay \
                + heat * gain

    def thermal_hold(self, h: float) -> tuple[float, float]:
        """(decay, heat gain [K/J]) of the winding over a hold of ``h`` s:
        T⁺ = T_a + (T − T_a)·e^{−h/τ} + Q·e^{−h/(2τ)}/C for the heat Q of the hold, which
        takes the heat as released at the hold's midpoint (relative error of the order
        (h/τ)²/24 of Q: 3e-11 for 1 ms against 60 s). Kept for the last duration."""
        key = round(h, 15)
        if key != self._thermal_key:
            self._thermal_key = key
            self._thermal_coefficients = (math.exp(-h / self.tau_th),
                                          math.exp(-0.5 * h / self.tau_th)
                                          / self.heat_capacity)
        return self._thermal_coefficients

    def continuous_current(self) -> float:
        """The current the winding can carry forever without passing T_max [A],
        sqrt((T_max − T_a)/(R_th·R(T_max))); inf without a thermal model or T_max."""
        if not self.thermal or not math.isfinite(self.t_max):
            return math.inf
        hot = self.r_ambient * (1.0 + self.alpha_r * (self.t_max - self.t_ambient))
        return math.sqrt(max(self.t_max - self.t_ambient, 0.0) / (self.r_th * hot))

    def _follow_temperature(self, t: float) -> None:
        """At a communication point: watch T_max, and let the plant's resistance follow
        the winding temperature, R = R_a (1 + α (T − T_a)), whenever it has moved by more
        than :data:`RESISTANCE_STEP` of itself (the holds are then computed anew; the
        controller's model keeps the resistance it believes)."""
        hot = self.temperature > self.t_max
        if hot != self.hot.saturated:
            self.hot.update(t, hot, self.temperature, self.t_max)
        if self.alpha_r == 0.0:
            return
        resistance = self.r_ambient * (1.0 + self.alpha_r * (self.temperature - self.t_ambient))
        if abs(resistance - self.params.R) <= self.RESISTANCE_STEP * self.params.R:
            return
        self.params = dataclasses.replace(self.params, R=resistance)
        self._make_steppers()
        self.resistance_updates += 1

    def saturation_time(self) -> float:
        """Time [s] the applied voltage has been at ±U_max so far."""
        return self.monitor.saturation_time(self.now)

    def regeneration_time(self) -> float:
        """Time [s] the reference governor has been in charge so far."""
        return self.regeneration.saturation_time(self.now)

    def following_error_time(self) -> float:
        """Time [s] the following error has been beyond the window so far."""
        return self.following.saturation_time(self.now)

    def current_limit_time(self) -> float:
        """Time [s] the current command has been at ±I_max so far."""
        return self.current_limit.saturation_time(self.now)

    def overcurrent_time(self) -> float:
        """Time [s] |i| has been beyond I_max at the samples so far."""
        return self.overcurrent.saturation_time(self.now)

    def _limit_current(self, t: float, u: float, command: float, current: float,
                       omega: float, error: float) -> tuple[float, bool]:
        """The law's voltage ``u`` [V], or, if its current command ``command`` [A] is
        beyond ±I_max, the current loop's voltage for ±I_max (without the jerk
        feedforward, which belongs to the command it replaces); and whether it was
        limited. ``current`` [A] and ``omega`` [rad/s] as the controller reads them."""
        i_max = self.i_max
        limited = not -i_max <= command <= i_max
        if limited != self.current_limit.saturated:
            self.current_limit.update(t, limited, error, command)
        if not limited:
            return u, False
        bound = i_max if command > 0.0 else -i_max
        return (self.gains.k_current * (bound - current) + self.model.R * bound
                + self.model.K_a * omega), True

    def _watch_current(self, t: float, current: float, error: float) -> None:
        """Record |i| [A] beyond I_max at a sample (flagged and timed)."""
        beyond = abs(current) > self.i_max
        if beyond != self.overcurrent.saturated:
            self.overcurrent.update(t, beyond, error, current)

    # -- servo law -----------------------------------------------------------------
    def control(self, t: float, ref: law.Reference, tau_load: float) -> float:
        """Drive voltage [V] at sample instant ``t`` (updates integrator and governor).

        The linear law on the external reference is applied whenever its current
        command is within ±I_max, it asks for no more than ``U_max`` and the governor
        is idle; so a feasible reference is tracked exactly as by the plain linear
        drive. Beyond I_max the current command is limited (the integrator frozen while
        limited in the direction of the error); beyond ``U_max`` the strategy decides
        (``STRATEGIES``).
        """
        p, m, g = self.params, self.model, self.gains
        q_r, qd_r, qdd_r, qddd_r = ref.at(t)
        theta_r, omega_r = q_r / p.k, qd_r / p.k
        alpha_r, jerk_r = qdd_r / p.k, qddd_r / p.k
        # The feedforward of the controller's model; the state as the sensors read it
        # (``measure`` at this sample when they are not perfect).
        i_ff = (m.P * alpha_r + m.Q + tau_load) / m.K_M
        u_ff = m.R * i_ff + m.L * m.P * jerk_r / m.K_M + m.K_a * omega_r
        x = self.x
        theta_m, current_m = (x[0], x[2]) if self.perfect_sensors else self.measured
        e_theta = theta_r - theta_m
        u = (u_ff + g.k_theta * e_theta + g.k_omega * (omega_r - x[1])
             + g.k_current * (i_ff - current_m) + g.k_integral * self.integral)
        monitor = self.monitor
        true_error = abs(q_r - p.k * x[0])  # the physical error, for the peak
        if true_error > monitor.peak_error:
            monitor.peak_error = true_error
        error = true_error if self.perfect_sensors else abs(q_r - p.k * theta_m)
        beyond = error > self.window
        if beyond != self.following.saturated:
            self.following.update(t, beyond, error, u)
        # Integration frozen while the current command is limited toward the error.
        frozen = limited = False
        if self.limits_current:
            self._watch_current(t, x[2], error)
            command = i_ff + (g.k_theta * e_theta + self.speed_gain * (omega_r - x[1])
                              + g.k_integral * self.integral) / self.loop_gain
            u, limited = self._limit_current(t, u, command, current_m, x[1], error)
            frozen = limited and (command > 0.0) == (e_theta > 0.0)
        u_max = self.u_max
        # Feasible: the law's own voltage, within U_max, and its own current command.
        within = -u_max <= u <= u_max
        feasible = within and not limited
        governor = self.governor
        if not governor.active:
            direct = self._without_governor(t, u, e_theta, error, beyond, within, feasible,
                                            frozen)
            if direct is not None:
                return direct
            governor.seed([theta_m, x[1], current_m])
            self.regeneration.update(t, True, error, u)
        load = m.Q + tau_load
        args = (theta_r, omega_r, alpha_r, jerk_r, load)
        u_gov, e_gov = self._track_virtual(governor.control(*args))
        # Hand back once caught up: the external reference's law is feasible, the
        # following error is within the window, and the two laws agree (bumpless).
        # Agreement alone is not enough: the two voltages can cross while the motor
        # is still far from the reference, and the linear law would then wind its
        # integrator up on that error.
        if feasible and not beyond and abs(u - u_gov) <= self.HANDOVER_FRACTION * u_max:
            governor.active = False
            if not frozen:
                self.integral += e_theta * self.control_period
            self.regeneration.update(t, False, error, u)
            monitor.update(t, False, error, u)
            return u
        if not -u_max <= u_gov <= u_max:
            # The motor left the virtual motor (load change, integrator): restart it
            # from the motor's state, so the tracking error cannot build up.
            governor.seed([theta_m, x[1], current_m])
            u_gov, e_gov = self._track_virtual(governor.control(*args))
        clipped = min(max(u_gov, -u_max), u_max)
        # Conditional integration: frozen while clipped in the direction of the error.
        if clipped == u_gov or (u_gov > u_max) != (e_gov > 0.0):
            self.integral += e_gov * self.control_period
        monitor.update(t, clipped != u_gov, error, u_gov)
        return clipped

    def _without_governor(self, t: float, u: float, e_theta: float, error: float,
                          beyond: bool, within: bool, feasible: bool,
                          frozen: bool) -> float | None:
        """The voltage [V] of a sample the governor is idle at, with the integrator's
        update: the law as is (within the limits, or current-limited without
        regeneration), or clipped at ±U_max (clamping, back-calculation, or within the
        window); None when the governor must start."""
        monitor, u_max = self.monitor, self.u_max
        if feasible or (within and (self.strategy != law.REGENERATION or not beyond)):
            # Within the limits, or current-limited without regeneration: as is.
            if not frozen:
                self.integral += e_theta * self.control_period
            if monitor.saturated:  # only a transition needs recording
                monitor.update(t, False, error, u)
            return u
        if self.strategy != law.REGENERATION or not beyond:
            clipped = u_max if u > u_max else -u_max
            if not frozen:
                if self.strategy == law.BACK_CALCULATION:
                    self.integral += self.control_period * (
                        e_theta + self.back_gain * (clipped - u))
                elif (u > u_max) != (e_theta > 0.0):
                    # Conditional integration: frozen while clipped toward the error.
                    self.integral += e_theta * self.control_period
            if not monitor.saturated:
                monitor.update(t, True, error, u)
            return clipped
        return None

    def _track_virtual(self, voltage: float) -> tuple[float, float]:
        """Servo law on the virtual motor's state; (voltage [V], angle error [rad]).

        The virtual motion's feedforward voltage is the virtual voltage itself.
        """
        g, xv, x = self.gains, self.governor.x, self.x
        theta_m, current_m = (x[0], x[2]) if self.perfect_sensors else self.measured
        e_theta = xv[0] - theta_m
        u = (voltage + g.k_theta * e_theta + g.k_omega * (xv[1] - x[1])
             + g.k_current * (xv[2] - current_m) + g.k_integral * self.integral)
        if self.limits_current:  # the same current limit on the virtual motor's law
            command = xv[2] + (g.k_theta * e_theta + self.speed_gain * (xv[1] - x[1])
                               + g.k_integral * self.integral) / self.loop_gain
            i_max = self.i_max
            if not -i_max <= command <= i_max:
                bound = i_max if command > 0.0 else -i_max
                u = (g.k_current * (bound - current_m) + self.model.R * bound
                     + self.model.K_a * x[1])
        return u, e_theta

    # -- stepping ---------------------------------------------------------------
    # The one function over the complexity bound, on purpose: its 1-kHz sample loop is
    # written out in locals (the linear law, the hold, the energy forms inlined): the
    # core of the hot-path work that made a run 1.23x faster, bit for bit
    # (python -m benchmarks.bench_main_job --before 243cf4b).
    def advance(self, t: float, h: float, u_in: float, ref: law.Reference,  # noqa: C901
                tau_load: float, tau_rate: float = 0.0, tau_acc: float = 0.0) -> None:
        """Advance the state from ``t`` to ``t + h`` [s] with inputs held.

        Servo mode: the host's instants are first snapped to the sample grid
        (:meth:`SampleGrid.span`), so a host whose time drifts off the grid in the last
        digits samples and steps exactly as one that counts ticks; a reference given at
        the communication point (``ref.t0 == t``) is moved with it. Voltage mode has no
        samples: the hold is the host's ``h`` (whole periods within the grid's tolerance:
        exactly those), and its saturation bookkeeping runs on the host's clock.

        ``tau_rate`` [N·m/s] and ``tau_acc`` [N·m/s²] extrapolate the load from the
        (snapped) step start: τ(t + s) = τ_load + τ_rate·s + τ_acc·s²/2, in the motor's
        dynamics (first- and second-order hold, :meth:`ExactStepper.ramp`) and at every
        sample inside the step. Both 0: the load is held, exactly as without them.
        A counterbalance takes its share off all three first; with friction the step is
        taken by :meth:`_advance_frictional`.
        """
        if self.counterbalance:
            kept = 1.0 - self.counterbalance
            tau_load, tau_rate, tau_acc = self.balanced(tau_load), kept * tau_rate, \
                kept * tau_acc
        if self.mode == 0:
            self._voltage_step(t, h, u_in, self.params.Q + tau_load, tau_rate, tau_acc)
            return
        if self.frictional:
            self._advance_frictional(t, h, ref, tau_load, tau_rate, tau_acc)
            return
        load = self.params.Q + tau_load
        start, t_end = self.grid.span(t, h)
        if ref.t0 == t:
            ref.t0 = start
        t = start
        # Tolerance for float time: instants closer than this are the same instant.
        eps = 1e-9 * self.control_period
        now = t
        varying = bool(tau_rate or tau_acc)
        tau_now, load_now, rate_now = tau_load, load, tau_rate
        # The loop runs ten times per 10-ms step: attributes are read into locals, the
        # hold's coefficients are unpacked once per distinct hold, and the products are
        # written out in the order of ExactStepper.step/step_varying (the same numbers).
        stepper, governor, monitor, q_load = self.stepper, self.governor, self.monitor, \
            self.params.Q
        following, window = self.following, self.window
        peak_v, peak_i, peak_p = self.peak_voltage, self.peak_current, self.peak_power
        e_in, e_i2, e_iw, e_load = self.energy_in, self.energy_i2, self.energy_iw, \
            self.energy_load
        e_copper, resistance = self.energy_copper, self.params.R
        thermal, temperature, t_ambient = self.thermal, self.temperature, self.t_ambient
        thermal_key = decay = gain = None
        t_start, period = self.t_start, self.control_period
        samples, u_applied, integral = self.samples_done, self.u_applied, self.integral
        x0, x1, x2 = self.x
        # control()'s linear law, inlined for the samples at which it is applied as is
        # (governor idle, voltage within U_max): the same operations in the same order.
        # The law's constants are the controller's model's (the transmission k is the
        # plant's); the sensors are read once per sample when they are not perfect.
        p, m, g, u_max = self.params, self.model, self.gains, self.u_max
        perfect = self.perfect_sensors
        limits_current, i_max = self.limits_current, self.i_max
        loop_gain, speed_gain = self.loop_gain, self.speed_gain
        overcurrent, current_limit = self.overcurrent, self.current_limit
        ref_q, ref_qd, ref_qdd, ref_qddd, ref_t0 = ref.q, ref.qd, ref.qdd, ref.qddd, ref.t0
        snap, crackle = ref.snap, ref.crackle
        higher = bool(snap or crackle)
        half_qdd, sixth_qddd, half_qddd = ref_qdd / 2.0, ref_qddd / 6.0, ref_qddd / 2.0
        snap_24, snap_6, snap_2 = snap / 24.0, snap / 6.0, snap / 2.0
        k, mass, k_m, q_static, r, k_a = p.k, m.P, m.K_M, m.Q, m.R, m.K_a
        l_p = m.L * m.P
        virtual_stepper = self.model_stepper
        k_theta, k_omega, k_current, k_integral = \
            g.k_theta, g.k_omega, g.k_current, g.k_integral
        held = None  # the (Φ, Γ) in the locals below
        ramp_held = None  # the (Γ₁, Γ₂) in the locals below
        forms = None  # the energy forms of the hold in the locals
        held_key = ramp_key = forms_key = None  # their period_key
        kept_holds, kept_ramps, kept_forms = stepper.period_caches()
        limit = t_end - eps
        while now < limit:
            if varying:
                offset = now - start
                tau_now = tau_load + offset * (tau_rate + 0.5 * offset * tau_acc)
                load_now = q_load + tau_now
                rate_now = tau_rate + offset * tau_acc
            next_sample = t_start + samples * period
            if next_sample <= now + eps:
                u = None
                if perfect:
                    theta_m, current_m = x0, x2
                else:
                    self.x = [x0, x1, x2]
                    theta_m, current_m = self.measure()
                if not governor.active:
                    # Reference.at(now), inlined (its operations, its order).
                    tau = now - ref_t0
                    if higher:
                        q_r = ref_q + tau * (ref_qd + tau * (half_qdd + tau * (
                            sixth_qddd + tau * (snap_24 + tau * crackle / 120.0))))
                        qd_r = ref_qd + tau * (ref_qdd + tau * (half_qddd + tau * (
                            snap_6 + tau * crackle / 24.0)))
                        qdd_r = ref_qdd + tau * (ref_qddd + tau * (snap_2 + tau * crackle / 6.0))
                        qddd_r = ref_qddd + tau * (snap + tau * crackle / 2.0)
                    else:
                        q_r = ref_q + tau * (ref_qd + tau * (half_qdd + tau * ref_qddd / 6.0))
                        qd_r = ref_qd + tau * (ref_qdd + tau * ref_qddd / 2.0)
                        qdd_r = ref_qdd + tau * ref_qddd
                        qddd_r = ref_qddd
                    theta_r, omega_r = q_r / k, qd_r / k
                    i_ff = (mass * (qdd_r / k) + q_static + tau_now) / k_m
                    u_ff = r * i_ff + l_p * (qddd_r / k) / k_m + k_a * omega_r
                    e_theta = theta_r - theta_m
                    u = (u_ff + k_theta * e_theta + k_omega * (omega_r - x1)
                         + k_current * (i_ff - current_m) + k_integral * integral)
                    error = abs(q_r - k * x0)
                    if error > monitor.peak_error:
                        monitor.peak_error = error
                    if not perfect:
                        error = abs(q_r - k * theta_m)  # as the drive sees it
                    if limits_current:
                        if (x2 > i_max or x2 < -i_max) != overcurrent.saturated:
                            u = None  # a transition: control() records it
                        else:
                            command = i_ff + (k_theta * e_theta + speed_gain * (omega_r - x1)
                                              + k_integral * integral) / loop_gain
                            if not -i_max <= command <= i_max or current_limit.saturated:
                                u = None  # limited, or leaving the limit: control()
                    if u is not None and -u_max <= u <= u_max and error <= window:
                        integral += e_theta * period
                        if monitor.saturated:  # only a transition needs recording
                            monitor.update(now, False, error, u)
                        if following.saturated:
                            following.update(now, False, error, u)
                    else:
                        u = None
                if u is None:  # beyond a limit or the governor's: control() in full
                    self.x, self.integral = [x0, x1, x2], integral
                    u = self.control(now, ref, tau_now)
                    integral = self.integral
                # Peaks at the sample instant, with the voltage before and after it.
                current = x2 if x2 >= 0.0 else -x2
                voltage = u if u >= 0.0 else -u
                if voltage > peak_v:
                    peak_v = voltage
                if current > peak_i:
                    peak_i = current
                if voltage * current > peak_p:
                    peak_p = voltage * current
                power = (u_applied if u_applied >= 0.0 else -u_applied) * current
                if power > peak_p:
                    peak_p = power
                u_applied = u
                samples += 1
                self.sample_time, self.sample_current = now, x2
                next_sample = t_start + samples * period
            until = min(next_sample, t_end)
            span = until - now
            if span > eps:
                # Whole periods repeat: while the rounded duration stays that of the
                # hold in the locals, ExactStepper would return that very hold (and it is
                # already its cache's most recent entry), so it is not asked again.
                # A new rounded duration: _recurring (the hit path of _kept).
                key = round(span, 15)
                if key != held_key:
                    hold, held_key = plant._recurring(stepper, kept_holds, key, span,
                                                stepper.matrices)
                    if hold is not held:
                        held = hold
                        (p00, p01, p02), (p10, p11, p12), (p20, p21, p22) = hold[0]
                        (g00, g01), (g10, g11), (g20, g21) = hold[1]
                if key != forms_key:
                    forms, forms_key = plant._recurring(stepper, kept_forms, key, span,
                                                        stepper.energy)
                el, i2, iw, lw = forms.evaluate(x1, x2, u_applied, load_now, rate_now, tau_acc)
                e_in += el
                e_i2 += i2
                e_iw += iw
                e_load += lw
                heat = resistance * i2
                e_copper += heat
                if thermal:
                    if key != thermal_key:  # the coefficients of this duration
                        decay, gain = self.thermal_hold(span)
                        thermal_key = key
                    temperature = t_ambient + (temperature - t_ambient) * decay + heat * gain
                if varying:
                    if key != ramp_key:
                        columns, ramp_key = plant._recurring(stepper, kept_ramps, key, span,
                                                       stepper.ramp)
                        if columns is not ramp_held:
                            ramp_held = columns
                            (r0, r1, r2), (s0, s1, s2) = columns
                    x0, x1, x2 = (
                        p00 * x0 + p01 * x1 + p02 * x2 + g00 * u_applied + g01 * load_now
                        + r0 * rate_now + s0 * tau_acc,
                        p10 * x0 + p11 * x1 + p12 * x2 + g10 * u_applied + g11 * load_now
                        + r1 * rate_now + s1 * tau_acc,
                        p20 * x0 + p21 * x1 + p22 * x2 + g20 * u_applied + g21 * load_now
                        + r2 * rate_now + s2 * tau_acc)
                else:
                    x0, x1, x2 = (
                        p00 * x0 + p01 * x1 + p02 * x2 + g00 * u_applied + g01 * load_now,
                        p10 * x0 + p11 * x1 + p12 * x2 + g10 * u_applied + g11 * load_now,
                        p20 * x0 + p21 * x1 + p22 * x2 + g20 * u_applied + g21 * load_now)
                if governor.active:  # the virtual motor: the controller's model
                    if varying:
                        governor.x = virtual_stepper.step_varying(
                            governor.x, governor.voltage, load_now, rate_now, tau_acc, span)
                    else:
                        governor.x = virtual_stepper.step(
                            governor.x, (governor.voltage, load_now), span)
            now = until
        self.x = [x0, x1, x2]
        self.samples_done, self.u_applied, self.integral = samples, u_applied, integral
        self.peak_voltage, self.peak_current, self.peak_power = peak_v, peak_i, peak_p
        self.energy_in, self.energy_i2, self.energy_iw, self.energy_load = \
            e_in, e_i2, e_iw, e_load
        self.energy_copper, self.temperature = e_copper, temperature
        self._peaks(u_applied, x2)  # the hold that ends the step
        self.now = t_end
        self._follow_temperature(t_end)

    def _voltage_step(self, t: float, h: float, u_in: float, load: float, rate: float,
                      acc: float) -> None:
        """:meth:`advance` in voltage mode: ``u_in`` [V] clipped and held over the host's
        step (whole periods within the grid's tolerance: exactly those), the load
        ``load + rate·s + acc·s²/2`` [N·m]; the saturation bookkeeping on the host's
        clock. With friction, stick or slip is decided at the step's start."""
        periods = self.grid.periods(h)
        hold = self.grid.duration(periods) if periods else h
        self.u_applied = min(max(u_in, -self.u_max), self.u_max)
        self.monitor.update(t, self.u_applied != u_in, 0.0, u_in)
        self._peaks(self.u_applied, self.x[2])
        if self.frictional:
            self._friction_sample(load)
            if hold > 0.0:
                self._friction_hold(self.u_applied, load, rate, acc, hold)
        else:
            if hold > 0.0:
                self._account(self.x, self.u_applied, load, rate, acc, hold)
            if (rate or acc) and hold > 0.0:
                self.x = self.stepper.step_varying(self.x, self.u_applied, load, rate, acc,
                                                   hold)
            else:
                self.x = self.stepper.step(self.x, (self.u_applied, load), hold)
        self._peaks(self.u_applied, self.x[2])
        self.now = t + h
        self._follow_temperature(self.now)

    # -- stepping with friction ----------------------------------------------------------
    def _friction_sample(self, load: float) -> None:
        """Decide stick or slip at a sample (or a voltage-mode step) with the load
        ``load`` = Q + τ_load [N·m] at the shaft: a joint that passed through rest is
        stopped, its kinetic energy counted as friction loss."""
        stick = self.stick
        if stick is None:
            return
        p, x = self.params, self.x
        kinetic = stick.params.kinetic(load, self.normal_force)
        # The torque that would move a joint at rest: K_M i − l (the speed is 0 then).
        if stick.decide(x[1], p.K_M * x[2] - load, kinetic):
            self.energy_friction += 0.5 * p.P * x[1] * x[1]
            x[1] = 0.0

    def _friction_hold(self, voltage: float, load: float, rate: float, acc: float,
                       h: float) -> None:
        """Step the motor over a hold of ``h`` s (> 0) with the voltage held and the
        load ``load + rate·s + acc·s²/2`` [N·m], the friction of the present period
        (:meth:`_friction_sample`) included, and add the hold to the accounts."""
        x = self.x
        stick = self.stick
        if stick is not None and stick.stuck:
            # Held by stiction: θ fixed, ω = 0, the winding alone (no load, no work).
            stepper = self.held_stepper
            el, i2, _, _ = stepper.energy(h).evaluate(0.0, x[2], voltage, 0.0)
            # (K_M = 0 and no load: the angle comes out as it went in, the speed 0.)
            after = stepper.step([x[0], 0.0, x[2]], (voltage, 0.0), h)
            iw = work = 0.0
        else:
            stepper = self.stepper
            coulomb = stick.torque if stick is not None else 0.0
            total = load + coulomb
            forms = stepper.energy(h)
            el, i2, iw, work = forms.evaluate(x[1], x[2], voltage, total, rate, acc)
            if rate or acc:
                after = stepper.step_varying(x, voltage, total, rate, acc, h)
            else:
                after = stepper.step(x, (voltage, total), h)
            # ∫(l + F)ω = ∫lω + F·Δθ: the Coulomb torque's share is friction loss.
            turned = coulomb * (after[0] - x[0])
            work -= turned
            lost = turned
            if self.params.B:
                lost += self.params.B * forms.speed_integral(x[1], x[2], voltage, total,
                                                             rate, acc)
            self.energy_friction += lost
        self._book(h, el, i2, iw, work)
        self.x = after

    def _advance_frictional(self, t: float, h: float, ref: law.Reference, tau_load: float,
                            tau_rate: float, tau_acc: float) -> None:
        """:meth:`advance` in servo mode for a joint with friction (the load already
        balanced).

        The same sampling, law and accounts as the frictionless path, written plainly:
        at each sample stick or slip is decided (:meth:`_friction_sample`) before the
        law reads the state, and each hold is stepped by :meth:`_friction_hold`.
        """
        q_load = self.params.Q
        start, t_end = self.grid.span(t, h)
        if ref.t0 == t:
            ref.t0 = start
        eps = 1e-9 * self.control_period
        now, governor = start, self.governor
        while now < t_end - eps:
            offset = now - start
            tau_now = tau_load + offset * (tau_rate + 0.5 * offset * tau_acc)
            rate_now = tau_rate + offset * tau_acc
            next_sample = self.t_start + self.samples_done * self.control_period
            if next_sample <= now + eps:
                self._friction_sample(q_load + tau_now)
                if not self.perfect_sensors:
                    self.measure()
                u = self.control(now, ref, tau_now)
                # Peaks at the sample instant, with the voltage before and after it.
                self._peaks(self.u_applied, self.x[2])
                self._peaks(u, self.x[2])
                self.u_applied = u
                self.samples_done += 1
                self.sample_time, self.sample_current = now, self.x[2]
                next_sample = self.t_start + self.samples_done * self.control_period
            until = min(next_sample, t_end)
            span = until - now
            if span > eps:
                self._friction_hold(self.u_applied, q_load + tau_now, rate_now, tau_acc, span)
                if governor.active:  # the virtual motor: the controller's model
                    load_now = q_load + tau_now
                    if rate_now or tau_acc:
                        governor.x = self.model_stepper.step_varying(
                            governor.x, governor.voltage, load_now, rate_now, tau_acc, span)
                    else:
                        governor.x = self.model_stepper.step(
                            governor.x, (governor.voltage, load_now), span)
            now = until
        self._peaks(self.u_applied, self.x[2])  # the hold that ends the step
        self.now = t_end
        self._follow_temperature(t_end)
