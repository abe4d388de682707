# Realtime profile of the gantry: applied over ../gantry.yaml when the suite runs on the wall
# clock, as a second --params-file (see realtime/servo_axis.yaml). An 8 ms position cycle on
# the fieldbus with the velocity loops in the drives (cyclic synchronous velocity) at 1 kHz,
# with the gains of ../gantry.yaml. The NC closing them over the fieldbus leaves no gains that
# damp the structure (docs/ros_cell.md); the 45-state plant costs about 1.1 ms of CPU per 4 ms
# of motion (warm bins) on top of rclpy's 2-2.5 ms per period, so a 4 ms cycle does not fit
# one core and 8 ms does (docs/performance.md).
/**:
  ros__parameters:
    rates:
      base_tick_hz: 125         # [Hz] the position-control cycle: 8 ms
      control_hz: 125           # [Hz]
      setpoint_hz: 125          # [Hz]
      monitor_hz: 125           # [Hz]
      clock_hz: 25              # [Hz]
      joint_states_hz: 25       # [Hz]
      plant_substeps: 8         # h = 1 ms, the plant step of the 1 kHz file
      command_delay_ticks: 1    # [periods] transport delay: the command of state k acts over period k + 1
      command_watchdog_ticks: 13   # [periods] 100 ms of missed slots in a row: safe state (zero speed)
      drive_velocity_loop_hz: 1000   # [Hz] the drives close the velocity loops (drives.*.controller.k_p, k_i as tuned at 1 kHz)
    ros:
      realtime_priority: 50     # SCHED_FIFO for the critical path
    monitor:
      # [m] the tunnel of this profile's reference cycle (1.23 mm in X, 1.22 mm in Z: the 8 ms cycle with d = 1), set as in
      # ../gantry.yaml: 1.5 x the deviation of the fastest correct move (1.85 mm), rounded up to 0.5 mm
      tolerance: 2.0e-3
