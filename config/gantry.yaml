# Three-axis gantry milling machine DX1200 with axis coupling: plant and drive parameters.
# Source: L. Wang et al., "The effect of axis coupling on machine tool dynamics determined by
# tool deviation", Int. J. Mach. Tools Manuf. 88 (2015) 71-81 (seed paper 002): Table 1
# (masses, inertias, L, b2, c1, c2, h3, h4), eqs. (1)-(10). Guides: HIWIN HG series catalogue
# (C, C0, preload classes). Values marked "identified" are the knee of the Pareto front between
# Table 2 ("Test" column, each order one mode branch tracked by MAC) and the coupling criterion of
# Section 5 (docs/gantry.md, "One parameter set"): no searched set meets both; this one has Table 2
# within 13.7 % and misses 5 of the criterion's 12 checks by at most a ln-distance of 0.81.
# `OPENBLAS_NUM_THREADS=1 .venv/bin/python bench/gantry_pareto.py front ...` shows the front.
# Drives: catalogue motors and screws, tuned gains (drives: below).
/**:
  ros__parameters:
    machine: gantry
    clock_mode: lockstep        # lockstep (simulated time) | realtime (wall clock)
    duration: 0.0               # [s] run length; 0 = the paper's motion (2.5 s)
    rates:
      base_tick_hz: 1000        # [Hz]
      control_hz: 1000          # [Hz] the three cascade controllers and the state
      setpoint_hz: 1000         # [Hz] coordinated three-axis setpoints
      monitor_hz: 1000          # [Hz] TCP deviation
      clock_hz: 100             # [Hz] /clock in lockstep
      joint_states_hz: 100      # [Hz] sensor_msgs/JointState for a ROS cell
      plant_substeps: 1         # h = 1 ms: the binned ETD2 integrator is accurate there (docs/gantry.md)
    setpoint:
      moving: xz                # axes that move with the paper's profile (x, y, z, xy, xz, yz, xyz)
      start: [0.4, 0.0, 0.0]    # [m] x, y, z at t = 0 (the paper does not state it; x = 0 is the symmetric case)
      v: 0.3                    # [m/s] 18 m/min, paper Section 5
    monitor:
      # [m] contour tunnel half-width per direction on the TCP, as contour monitoring is commissioned: 1.5 x the deviation of the machine's fastest correct move
      # (its reference cycle, the X-Z move at 18 m/min: 41.1 um in Z, following error and structure; 1.5 x = 61.7 um), rounded up to 10 um
      tolerance: 70.0e-6
    ros:
      joint_names: ['x', 'y', 'z']   # one joint per axis (quoted: ROS reads a bare y as a boolean)
      frame_id: machine
      realtime_priority: 0      # realtime: SCHED_FIFO priority of plant, controller, generator (0: normal; 50 holds 1 kHz far better but takes the cores from the rest: docs/performance.md)
      tcp_magnification: 1000.0 # [-] the tcp_actual frame shows the TCP deviation 1000x (docs/ros_cell.md)
      # the robot description's joint limits (urdf/gantry.urdf.xacro; the paper gives no travels):
      travel_min: [-0.8, -0.9, 0.0]   # [m] x, y, z: X on its 1.6 m screw (Fig. 9 at x = 800 mm), Y on its 2.2 m screws (Fig. 8c at y = +-900 mm), Z 0-550 mm (Table 2)
      travel_max: [0.8, 0.9, 0.55]    # [m]
      v_max: [1.667, 1.667, 0.833]    # [m/s] the B23MACH's 5000 rpm on the 20 / 20 / 10 mm leads
    recording:
      topics: [setpoint, command, state, tcp_deviation, run_status]
      compression: none
    plant:
      bodies:
        m1: 1454.0        # [kg] beam, Table 1
        m2: 240.0         # [kg] ram, Table 1
        m3: 638.0         # [kg] headstock-spindle, Table 1
        m4: 8.0           # [kg] tool, Table 1
        J1x: 92.0         # [kg m^2] Table 1 J1z (Table lists CAD axes: machine x,y,z = table z,x,y)
        J1y: 969.0        # [kg m^2] Table 1 J1x
        J1z: 923.0        # [kg m^2] Table 1 J1y
        J2x: 12.0         # [kg m^2] Table 1 J2z
        J2y: 19.0         # [kg m^2] Table 1 J2x
        J2z: 8.0          # [kg m^2] Table 1 J2y
        J3x: 206.0        # [kg m^2] Table 1 J3z
        J3y: 210.0        # [kg m^2] Table 1 J3x
        J3z: 14.0         # [kg m^2] Table 1 J3y (headstock long axis vertical)
      geometry:
        L: 2.320          # [m] beam carriage span in X, Table 1
        b2: 0.420         # [m] beam carriage spacing in Y, Table 1
        c1: 0.172         # [m] beam carriage centre -> ram guides (Y), Table 1
        c2: 0.283         # [m] ram guides -> headstock CG (Y), Table 1
        h3: 0.420         # [m] ram guide centre -> headstock CG at z3g = 0, Table 1
        h4: 0.630         # [m] headstock CG -> tool, Table 1
        H1: 0.453792      # [m] beam CG above bed carriage plane, identified (prior 0.38)
        H2: 0.223009      # [m] ram guide centre above bed carriage plane, identified (prior 0.38)
        z3c: 0.200367     # [m] z3g where headstock CG passes its carriage centre, identified (prior 0.275)
        zY: -0.0991275    # [m] Y screw height above bed carriage plane, identified (screws below the rails; prior 0)
        a2: 0.59577       # [m] ram rail spacing (Z), identified
        s2: 0.762474      # [m] ram carriage spacing (X), identified
        a3: 0.350881      # [m] headstock rail spacing (X), identified
        s3: 0.817433      # [m] headstock carriage spacing (Z), identified
      guides:
        joint1:           # beam on bed: 4x HIWIN HGH45CA
          C: 77570.0      # [N] dynamic load rating, HIWIN HG catalogue
          C0: 102710.0    # [N] static load rating, HIWIN HG catalogue
          preload_ratio: 0.0448025  # [-] P/C, identified (light-to-medium preload, ZA class from about 0.05 C; prior 0.05)
          D_w: 0.0079375  # [m] ball diameter, estimate (5/16 in)
          z: 12           # [-] loaded balls per row, estimate
          conformity: 0.52  # [-] groove radius / ball diameter, estimate
          alpha_deg: 45.0 # [deg] contact angle, HIWIN HG (45 deg circular arc)
          E: 2.08e11      # [Pa] bearing steel
          nu: 0.3         # [-]
        joint2:           # ram on beam: 4x HIWIN HGH35CA; loads: weight + inertia of ram, headstock, tool (eqs. 8-10 statics)
          C: 49520.0      # [N] HIWIN HG catalogue
          C0: 69160.0     # [N] HIWIN HG catalogue
          preload_ratio: 0.0338485  # [-] identified (light preload Z0-ZA; prior 0.05)
          D_w: 0.00635    # [m] estimate
          z: 11           # [-] estimate
          conformity: 0.52  # [-] estimate
          alpha_deg: 45.0 # [deg]
          E: 2.08e11      # [Pa]
          nu: 0.3         # [-]
        joint3:           # headstock on ram: 4x HIWIN HGH35CA; loads: inertia of headstock and tool (weight on the Z screw)
          C: 49520.0      # [N] HIWIN HG catalogue
          C0: 69160.0     # [N] HIWIN HG catalogue
          preload_ratio: 0.107027   # [-] identified (heavy preload ZB, about 0.1 C; prior 0.05)
          D_w: 0.00635    # [m] estimate
          z: 11           # [-] estimate
          conformity: 0.52  # [-] estimate
          alpha_deg: 45.0 # [deg]
          E: 2.08e11      # [Pa]
          nu: 0.3         # [-]
      drive_stiffness:
        k_y: 4.97163e8    # [N/m] per gantry side (two Y screws), identified
        k_x: 2.20662e9    # [N/m] X stiffness of the ram's X joint, identified: an equivalent of parallel paths, ~9x one 40 mm screw chain (docs/gantry.md)
        k_z: 2.35481e8    # [N/m] Z screw chain (32 x 10 over 0.45 m: ~1.7e8 N/m), identified
      damping:
        zeta: 0.003       # [-] eq. (5) c_i = 2 zeta K_ii / (2 pi f_ref); the paper's vibration "continues for some seconds" (Sec. 5.1, 5.2), docs/gantry.md
        f_ref: 80.0       # [Hz] between the first modes (50-125 Hz): with zeta 0.003 the three lowest modes damp at 0.0024-0.0047, inside the paper's 0.002-0.005 (Sec. 5.1, 5.2)
      gravity: false      # [-] weight in the EOM (paper's appendix: none); guide loads include it always
      x_initial: 0.0      # [m]
      y_initial: 0.0      # [m]
      z_initial: 0.0      # [m]
    drives:
      # Feed drives (not in the paper, which prescribes the axis motion). Catalogue data, chosen and
      # tuned with bench/gantry_drive_design.py (docs/gantry.md, "Drives and their tuning").
      # Motor on every axis: printed-armature DC servo motor B23MACH, the catalogue motor of the
      # servo axis (config/servo_axis.yaml: rated 7.0 N m at 3000 rpm, 2.2 kW, k_E 53 V/1000 rpm,
      # k_T 50.6 N cm/A, R_t 0.9 ohm, L_a < 250 uH, J_m 23000 g cm^2, peak 50 N m / 100 A, max 5000 rpm).
      # T_el = L/R < 0.28 ms, well under the 1 ms control period: the paper's voltage-output PI
      # velocity loop works without a current loop (a 6 mH motor, T_el 6.7 ms, lags by mm: docs/gantry.md).
      # Screws: ISO 3408 ball screws 40 x 20 (X, Y) and 32 x 10 (Z) (HIWIN/THK catalogue sizes);
      # inertia pi rho d^4 l / 32 of the nominal diameter (steel 7850 kg/m^3) plus the coupling
      # (KTR ROTEX GS 24 hubs, 1.3e-4 kg m^2, as on the servo axis). Catalogue limits at the paper's
      # motion (18 m/min, 4.5 m/s^2 peak), per motor, full model: see docs/gantry.md.
      # Gains: discrete closed-loop eigenvalues at 1 kHz (45-state GantryPlant linearised at
      # x = 0.4, z = 0.275 m, checked at 6 more bins): all |z| <= 0.9926, the least damped closed-loop
      # mode at zeta 0.0076 (above the structure's own 0.0024), stable with k_p and k_i doubled and for
      # kv 625-6025 1/min (bench/gantry_drive_design.py --design, rounded). Integral time k_p/k_i
      # 2.5 / 3 / 1.6 ms (X / Y / Z).
      x:                  # ram (ram + headstock + tool 886 kg), one motor, screw 40 x 20, 1.6 m
        R: 0.9            # [ohm] B23MACH catalogue terminal resistance
        L: 2.5e-4         # [H] B23MACH catalogue upper bound "< 250 uH"
        k_T: 0.506        # [N m/A] B23MACH catalogue 50.6 N cm/A
        k_e: 0.506        # [V s/rad] B23MACH catalogue 53 V/1000 rpm (= k_T in SI)
        J_motor: 2.3e-3   # [kg m^2] B23MACH catalogue 23000 g cm^2
        J_screw: 3.29e-3  # [kg m^2] screw 40 mm x 1.6 m (3.16e-3) + coupling (1.3e-4)
        p: 0.020          # [m] lead 20 mm: 900 rpm at 18 m/min
        c_v: 200.0        # [N s/m] viscous guide + screw friction, estimate
        i_max: 100.0      # [A] B23MACH catalogue peak current (amplifier limit)
        controller: {kv_per_min: 2500.0, k_FF: 1.0, k_p: 8.0, k_i: 3200.0, V_max: 220.0}  # [1/min, -, V s/rad, V/rad, V] 220 V bus
      y:                  # beam (1454 kg + X axis 886 kg), two motors on two screws 40 x 20, 2.2 m, one per gantry side;
        #                   one equivalent drive: both armatures on the same voltage (parallel):
        #                   R/2, L/2, k_e and k_T per total ampere unchanged, J and i_max doubled
        R: 0.45           # [ohm] 0.9 / 2
        L: 1.25e-4        # [H] 2.5e-4 / 2
        k_T: 0.506        # [N m/A] torque of both motors per ampere of their summed current
        k_e: 0.506        # [V s/rad]
        J_motor: 4.6e-3   # [kg m^2] 2 x 2.3e-3
        J_screw: 8.94e-3  # [kg m^2] 2 x (screw 40 mm x 2.2 m, 4.34e-3, + coupling 1.3e-4)
        p: 0.020          # [m] lead 20 mm: 900 rpm (critical speed of 2.2 m fixed-fixed about 1500 rpm)
        c_v: 500.0        # [N s/m] estimate
        i_max: 200.0      # [A] 2 x 100 A
        controller: {kv_per_min: 2500.0, k_FF: 1.0, k_p: 12.0, k_i: 4000.0, V_max: 220.0}  # [1/min, -, V s/rad, V/rad, V]
      z:                  # headstock + tool 646 kg, one motor, screw 32 x 10, 0.9 m; weight counterbalanced
        R: 0.9            # [ohm] B23MACH
        L: 2.5e-4         # [H]
        k_T: 0.506        # [N m/A]
        k_e: 0.506        # [V s/rad]
        J_motor: 2.3e-3   # [kg m^2]
        J_screw: 8.6e-4   # [kg m^2] screw 32 mm x 0.9 m (7.3e-4) + coupling (1.3e-4)
        p: 0.010          # [m] lead 10 mm: 1800 rpm at 18 m/min
        c_v: 200.0        # [N s/m] estimate
        i_max: 100.0      # [A]
        controller: {kv_per_min: 2500.0, k_FF: 1.0, k_p: 4.0, k_i: 2500.0, V_max: 220.0}  # [1/min, -, V s/rad, V/rad, V]
