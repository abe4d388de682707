# feed_axis_sim: the ball-screw servo axis of seed paper 000 set up for the paper's kv sweep
# (Section 7, Fig. 11, Table 1, eq. 22): config/servo_axis.yaml with the values the paper leaves
# out - the reference cycle (Fig. 8a is not in the text), the feed-forward k_FF and the velocity-loop
# gain k_p (neither is given) - IDENTIFIED against Table 1 by
# `feed-axis-sim identify servo-table1 config/servo_axis.yaml`: fitted on every other row of Table 1,
# validated on the rest (the misprinted kv = 2500 row left out of both). The plant is servo_axis.yaml's
# (catalogue and paper values, k_S_A identified against f1 = 152 Hz); every other value keeps the
# source its comment gives.
# RMS of the scaled residuals: fit 0.091, validation 0.095 (1 = a column's span).
# On this file: tau drops 16.5 % (paper 14.8), the energy rises 55.4 %
# (paper 54.6), the error changes sign 1x (paper once, at ~2690 1/min), C is
# lowest at 2725 1/min (paper 2725): docs/servo_table1.md.
# Run: feed-axis-sim study servo-kv-sweep config/servo_axis_table1.yaml
/**:
  ros__parameters:
    machine: servo_axis
    clock_mode: lockstep        # lockstep (simulated time) | realtime (wall clock)
    duration: 0.0               # [s] run length; 0 = one reference cycle
    rates:
      base_tick_hz: 1000        # [Hz] every rate below divides it
      control_hz: 1000          # [Hz] position/velocity loop and state publication
      setpoint_hz: 1000         # [Hz] setpoint generator (controller holds the latest)
      monitor_hz: 1000          # [Hz] TCP deviation monitor
      clock_hz: 100             # [Hz] /clock in lockstep (for use_sim_time nodes; the generator paces on it)
      joint_states_hz: 100      # [Hz] sensor_msgs/JointState for a ROS cell
      plant_substeps: 10        # plant steps per control period (h = 0.1 ms), command held
    plant:
      zeta: 0.03                # [-] modal damping ratio at the first mode, paper Section 5 (3 %)
      position_feedback: motor_encoder   # indirect measuring system (encoder on the motor), as on the paper's Siemens axis
      x3_initial: 0.4           # [m] slide at mid-stroke at t = 0
      motor:
        # Permanent-magnet DC servo motor (the paper models the drive as a DC motor, eq. 1):
        # printed-armature DC servo motor B23MACH (B/BR series catalogue: rated 7.0 N m at 3000 rpm,
        # 2.2 kW, k_E 53 V/1000 rpm, k_T 50.6 N cm/A, R_t 0.9 ohm, L_a < 250 uH, J_m 23000 g cm^2,
        # peak 50 N m / 100 A). Its low armature inductance (T_el < 0.3 ms) suits the paper's
        # voltage-output velocity loop; a PMSM with T_el = 7 ms would need the drive's current loop.
        R: 0.9                  # [ohm] catalogue terminal resistance
        L: 2.5e-4               # [H] catalogue upper bound "< 250 uH"
        k_T: 0.506              # [N m/A] catalogue 50.6 N cm/A
        k_e: 0.506              # [V s/rad] catalogue 53 V/1000 rpm = 0.506 V s/rad (= k_T in SI)
        J_rotor: 2.3e-3         # [kg m^2] catalogue 23000 g cm^2
        k_M_T: 2.5e+4           # [N m/rad] shaft 19 mm x 40 mm, G pi d^4 / 32 l (physics; not in the catalogue)
        i_max: 100.0            # [A] catalogue peak current
      driveline:
        # Elastomer jaw coupling, KTR ROTEX GS size 24, 98 Sh A spider (catalogue class values:
        # dynamic torsional stiffness of the order 5e3 N m/rad, hub inertia ~1.3e-4 kg m^2 in total).
        k_EJ_T: 4900.0          # [N m/rad] coupling torsional stiffness (catalogue class, see above)
        J_EJ: 1.3e-4            # [kg m^2] coupling inertia, half to each side (eq. 2, 4)
        d_end: 0.030            # [m] screw end journal diameter (bearing seat of a 30 mm support bearing)
        l_end: 0.10             # [m] journal length, coupling to the threaded part
      screw:
        # Ball screw 50 x 10 mm (ISO 3408 size, e.g. HIWIN/THK catalogue: nominal 50 mm, lead 10 mm,
        # 6.35 mm balls, root diameter ~44 mm). Fixed bearing at the motor end, floating far end.
        p: 0.010                # [m] lead
        d_r: 0.044              # [m] root diameter
        length: 1.10            # [m] total length
        L_a: 0.15               # [m] fixed bearing to nut at x3 = 0
        stroke: 0.80            # [m] usable stroke
        E: 2.06e+11             # [Pa] steel
        G: 7.93e+10             # [Pa] steel
        rho: 7850.0             # [kg/m^3] steel
        k_B_A: 1.0e+9           # [N/m] support bearing pack, angular-contact thrust bearings 40TAC90B, DF pair (catalogue class ~1000 N/um)
        k_12_A: 1.1e+9          # [N/m] preloaded double nut 50-10, catalogue rigidity class ~1100 N/um
        k_23_A: 2.0e+9          # [N/m] nut flange to slide (bolted flange, FE estimate class as in the paper)
        m_BN: 3.0               # [kg] nut with flange (catalogue class for 50-10 double nut)
        m_S: 150.0              # [kg] slide with its load
        k_S_A: 3.4405e+8        # [N/m] metal support of the axis: IDENTIFIED (`feed-axis-sim identify servo-axis`) so that f1 = 152 Hz at mid-stroke
      friction:
        # Screw friction torque vs screw speed (paper Fig. 6, a measured curve; the figure is not in the text).
        # Stribeck curve (eq. of seed 001, delta = 2): breakaway torque of a preloaded 50 mm nut + seals,
        # catalogue drag-torque class 0.5-1.5 N m; regularised through zero over omega_eps.
        model: stribeck
        T_c: 0.8                # [N m] Coulomb (running) torque
        T_s: 1.1                # [N m] breakaway torque
        omega_s: 5.0            # [rad/s] Stribeck speed (~50 rpm)
        delta: 2.0              # [-] Stribeck exponent
        b_v: 1.0e-3             # [N m s/rad] viscous part (lubricant)
        omega_eps: 0.2          # [rad/s] zero-speed regularisation (~2 rpm, 0.3 mm/s at the slide)
        table_csv: ""           # used with model: table (rows speed_rad_s, torque_Nm)
    controller:
      # Cascade P + feed-forward / PI velocity loop, voltage output (paper Fig. 3).
      # The everyday controller: full feed-forward (k_FF = 1), as a CNC axis is commissioned for
      # contouring, so that the following error does not grow with the feed, and a stiff velocity
      # loop (k_p = 6 V s/rad). The paper's kv sweep (Table 1) ran with a feed-forward and a velocity
      # loop it does not give; those identified against Table 1 (k_FF 0.77, k_p 1.7 V s/rad), with
      # its reference cycle, are in config/servo_axis_table1.yaml (docs/servo_table1.md).
      kv_per_min: 2725.0        # [1/min] paper Table 1 optimum
      k_FF: 0.710213        # [-] velocity feed-forward: identified against Table 1 (identify servo-table1)
      k_p: 1.43445          # [V s/rad] velocity-loop P gain (not in the paper): identified against Table 1 (identify servo-table1)
      k_i: 95.6302          # [V/rad] k_p / 15 ms, the integral time of servo_axis.yaml (catalogue tuning, not fitted)
      V_max: 220.0              # [V] PWM amplifier on a 220 V DC bus (rated 172 V at 3000 rpm)
    limits:
      # Soft limits and contour monitoring of the CNC (see feed_axis_sim/control/guard.py).
      travel_min: 0.0           # [m] lower software limit (start of the stroke)
      travel_max: 0.8           # [m] upper software limit (end of the stroke)
      v_max: 0.6                # [m/s] axis maximum speed: rapid 30 m/min + 20 % (3600 rpm < 5000 rpm motor max)
      following_error_limit: 2.0e-3   # [m] contour monitoring (about 0.1 x the P-loop lag v/kv at rapid)
      overtravel: 0.002         # [m] software limit switch beyond the travel
      brake_deceleration: 4.0   # [m/s^2] braking ramp after an alarm (= the axis's a_max)
    setpoint:
      # Reference cycle of Table 1 (Fig. 8a is not in the text): standstill at mid-stroke, then
      # mid-stroke -> mid-stroke + D -> back, rapid positioning moves (trapezoid, acceleration-limited);
      # the standstill, travel and acceleration identified, the dwell after each move as in
      # servo_axis.yaml (it draws no energy).
      profile: trapezoid    # rapid positioning, jerk-free (BRISK) acceleration: not fitted
      start: 0.4                # [m] mid-stroke
      waypoints: [0.405509, 0.4]  # [m] mid-stroke + travel D = 5.509 mm, back to mid-stroke: identified against Table 1 (identify servo-table1)
      v_max: 0.5            # [m/s] rapid traverse 30 m/min (servo_axis.yaml), not reached: the move is acceleration-limited
      a_max: 2.07438        # [m/s^2] identified against Table 1 (identify servo-table1)
      j_max: 200            # [m/s^3] servo_axis.yaml's, unused by the trapezoid profile
      initial_dwell: 1.2186  # [s] standstill at mid-stroke before the move, counted in tau: identified against Table 1 (identify servo-table1)
      dwell: 0.5                # [s]
      repeat: 1
    monitor:
      tolerance: 50.0e-6        # [m] tolerance tunnel half-width on the slide (TCP) deviation (the Table 1 study's band)
    ros:
      joint_names: [x]          # one joint per axis
      frame_id: machine         # header.frame_id of joint_states
      realtime_priority: 0      # realtime: SCHED_FIFO priority of plant, controller, generator (0: normal; 50 holds 1 kHz far better but takes the cores from the rest: docs/performance.md)
    recording:
      topics: [setpoint, command, state, tcp_deviation, run_status]
      compression: none         # none | zstd (MCAP chunk compression)
