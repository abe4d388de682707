# Stepper-driven precision linear micro-stage (seed paper 001, "Micro-Motion Characteristic
# Analysis of Precision Linear Motion Platform Based on Component-Refined Modeling").
# Plant: feed_axis_sim.models.stepper_stage.StepperStageParams (eqs. (1)-(5) of the paper);
# driver: feed_axis_sim.control.stepper_driver.StepperDriverParams. SI units throughout.
# Sources: Table 1 (Oriental Motor PKP223D15 catalogue data as printed in the paper),
# Table 2 (platform), the paper's text (delta = 2), and, for what the paper leaves out
# (its Table 3 is a copy of Table 2), physics/catalogue choices or the identification
# feed_axis_sim.analysis.stepper_strokes.identify_unknowns against the published velocity
# extrema (10 um: 1.69 / -0.7 mm/s, 20 um: 1.77 / -0.3 mm/s, 100 um: mean 1 mm/s).
# See docs/stepper_stage.md.
/**:
  ros__parameters:
    machine: stepper_stage
    clock_mode: lockstep        # lockstep (simulated time) | realtime (wall clock)
    duration: 0.0               # [s] run length; 0 = the pulse train plus setpoint.settle
    rates:
      base_tick_hz: 10000       # [Hz] 0.1 ms: the interferometer's sampling in the paper (sec. 4)
      control_hz: 10000         # [Hz] driver update and state publication
      setpoint_hz: 10000        # [Hz] pulse-train samples (pulse times resolved to 0.1 ms)
      monitor_hz: 10000         # [Hz]
      clock_hz: 100             # [Hz] /clock in lockstep
      joint_states_hz: 100      # [Hz] sensor_msgs/JointState for a ROS cell
      plant_substeps: 1         # the plant splits internally to h_max
    setpoint:
      frequency: 200.0          # [Hz] pulse rate; paper sec. 4
      count: 20                 # [-] 20 full steps = 100 um stroke (paper: 10/20/50/100 um)
      direction: 1              # [-] +1 / -1
      t_start: 0.01             # [s] first pulse
      settle: 0.08              # [s] run time after the last pulse
    monitor:
      # [m] tunnel on the deviation from the ideal pulse position, as contour monitoring is commissioned: 1.5 x the deviation of the machine's fastest correct move
      # (its reference strokes: 8.3 um, 1.7 full steps), rounded up to 3 full steps; a breach means a fault
      tolerance: 15.0e-6
    ros:
      joint_names: [x]          # the table's axis
      frame_id: stage
      realtime_priority: 0      # realtime: SCHED_FIFO priority of plant, controller, generator (0: normal; 50 holds 1 kHz far better but takes the cores from the rest: docs/performance.md)
      tcp_magnification: 1000.0 # [-] the tcp_actual frame shows the deviation 1000x (docs/ros_cell.md)
      # the robot description's joint limits (urdf/stepper_stage.urdf.xacro; the paper gives no travel):
      travel_min: [0.0]         # [m] estimate: a 25 mm micro-stage, the catalogue class of a 1 mm-lead stage with a 28 mm stepper
      travel_max: [0.025]       # [m]
      v_max: [0.005]            # [m/s] estimate: 1000 full steps/s (300 rpm), where a 28 mm hybrid stepper's pull-out torque falls off
    recording:
      topics: [setpoint, command, state, tcp_deviation, run_status]
      compression: none
    plant:
      motor:
        T_hold: 0.095           # [N m] maximum excitation (holding) torque, two phases on; Table 1
        I_rated: 1.5            # [A] rated current per phase; Table 1
        R: 1.18                 # [ohm] winding resistance per phase; Table 1
        L: 0.96e-3              # [H] winding inductance per phase (0.96 mH); Table 1
        p: 50                   # [-] number of rotor teeth (1.8 deg full step); Table 1
        J_m: 1.0e-6             # [kg m^2] rotor moment of inertia; Table 1
        V_rated: 1.77           # [V] rated voltage per phase (= R I_rated); Table 1
        B_m: 1.0e-5             # [N m s/rad] rotor viscous damping; Table 1
      coupling:
        J_c: 3.0e-7             # [kg m^2] coupling moment of inertia; Table 2
        k_c: 44.0               # [N m/rad] torsional stiffness; Table 2
        B_c: 1.0e-6             # [N m s/rad] torsional damping; Table 2
        split: 0.5              # [-] share of J_c on the motor shaft; paper sec. 2.2 ("distributed between" the shafts), halves
      screw:
        J_s: 3.36e-7            # [kg m^2] lead screw shaft moment of inertia; Table 2
        B_s: 1.0e-5             # [N m s/rad] rotational damping of the screw shaft; Table 2
        lead: 1.0e-3            # [m/rev] lead 1 mm/rev; Table 2 (5 um per 1.8 deg step)
      nut:
        m_T: 0.2                # [kg] mass of nut and load; Table 2
        k_n: 1.5e+4             # [N/m] contact stiffness of the balls; Table 2
        b_n: 11.31              # [N s/m] nut translational damping on the guide; identified (zeta = 0.10 on k_n, m_T; cf. Fig. 9: six decaying peaks)
      lead_error:
        C: 1.0e-6               # [m] amplitude; chosen: within the stage's 5 um unidirectional accuracy (sec. 4), ISO 3408 C5-class wobble
        T: 1.0e-3               # [m] period = one screw turn (periodic lead error v_2pi); chosen
        phi: 0.0                # [rad] initial phase; chosen (the extrema do not depend on it: 2 pi C / T < 1 %)
      screw_friction:
        T_cs: 1.0e-3            # [N m] Coulomb torque; chosen: miniature preloaded ball screw drag torque class 0.5-3 mN m
        T_ss: 1.5e-3            # [N m] static torque; chosen: 1.5 x Coulomb
        omega_ss: 0.6           # [rad/s] Stribeck speed (0.1 mm/s at the table); chosen
        delta_s: 2.0            # [-] exponent; paper sec. 3 (delta = 2, ref. [13])
        omega_eps: 0.2          # [rad/s] zero-speed regularisation (32 um/s at the table); numerics
      nut_friction:
        f_cn: 0.0153            # [N] Coulomb force; identified (mu = 0.008 of the 0.2 kg load, miniature rolling guide with seals)
        f_sn: 0.02295           # [N] static force; chosen ratio f_sn / f_cn = 1.5, scaled with the identified f_cn
        v_sn: 1.0e-4            # [m/s] Stribeck speed 0.1 mm/s; chosen (rolling guides 0.05-1 mm/s)
        delta_n: 2.0            # [-] exponent; paper sec. 3 (delta = 2, ref. [13])
        v_eps: 1.0e-5           # [m/s] zero-speed regularisation (1 % of the 1 mm/s mean speed); numerics
      h_max: 1.0e-4             # [s] largest internal integration step (Lawson RK4 sub-steps above it); numerics
    driver:
      mode: voltage             # voltage (constant-voltage L/R drive at V_rated, the paper's eq. (1) input) | chopper
      # excitation: two_phase (default: both phases on, the catalogue's holding-torque drive, with which the
      # unknowns are identified) | one_phase (wave drive, as the paper's text and eq. (1) read); docs/stepper_stage.md
      microsteps: 1             # [-] 1 = full step (the paper: 5 um per pulse)
      V_rated: 1.77             # [V] phase voltage of the voltage drive; Table 1
      I_rated: 1.5              # [A] chopper current setting; Table 1
      R: 1.18                   # [ohm] phase resistance for the chopper feed-forward; Table 1
      V_supply: 24.0            # [V] chopper supply; Oriental Motor CVD driver class, 24 VDC
      K_i: 5.0                  # [V/A] chopper current-regulator gain (K_i h / L = 0.5 at h = 0.1 ms); chosen
