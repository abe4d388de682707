# feed_axis_sim: ball-screw servo axis of a horizontal machining centre (seed paper 000).
# ROS 2 parameter file: `--ros-args --params-file config/servo_axis.yaml` for every node, and
# `feed-axis-sim simulate|launch|study config/servo_axis.yaml` for the batch path.
# SI units throughout. Each value states its source; "identified" values are fitted by
# `feed-axis-sim identify servo-axis` against the paper's published result (first natural
# frequency 152 Hz with the nut at mid-stroke, Section 5).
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
      k_FF: 1.0                 # [-] full velocity feed-forward
      k_p: 6.0                  # [V s/rad] velocity-loop P gain (closed-loop eigenvalues: stable with margin for kv 625-6025)
      k_i: 400.0                # [V/rad] velocity-loop I gain (integral time k_p/k_i = 15 ms)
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
      # Reference cycle (the paper's Fig. 8a is not in the text): mid-stroke -> end of stroke -> mid-stroke,
      # with dwells, at the rapid traverse of the axis (30 m/min).
      profile: jerk_limited     # trapezoid | jerk_limited | cubic
      start: 0.4                # [m] mid-stroke
      waypoints: [0.8, 0.4]     # [m] end of stroke, back to mid-stroke
      v_max: 0.5                # [m/s] rapid traverse 30 m/min
      a_max: 4.0                # [m/s^2]
      j_max: 200.0              # [m/s^3]
      initial_dwell: 0.2        # [s]
      dwell: 0.5                # [s]
      repeat: 1
    monitor:
      # [m] tolerance tunnel half-width on the slide (TCP) deviation, as contour monitoring is commissioned: 1.5 x the deviation of the machine's fastest correct move
      # (its reference cycle at v_max, a_max, j_max: 121.5 um), rounded up; a breach means a fault
      tolerance: 200.0e-6
    ros:
      joint_names: [x]          # one joint per axis
      frame_id: machine         # header.frame_id of joint_states
      realtime_priority: 0      # realtime: SCHED_FIFO priority of plant, controller, generator (0: normal; 50 holds 1 kHz far better but takes the cores from the rest: docs/performance.md)
      tcp_magnification: 1000.0 # [-] the tcp_actual frame shows the deviation 1000x (docs/ros_cell.md); joint limits: limits.*
    recording:
      topics: [setpoint, command, state, tcp_deviation, run_status]
      compression: none         # none | zstd (MCAP chunk compression)
