# Realtime profile of the servo axis: applied over ../servo_axis.yaml when the suite runs on
# the wall clock (feed-axis-sim launch --mode realtime; ros2 launch ... clock_mode:=realtime),
# as a second --params-file. The suite's nodes cost about 2.4 ms of one core per control
# period in rclpy (docs/performance.md), so a 1 kHz loop does not hold on a 2-core machine;
# a 4 ms cycle does, as a CNC's position cycle on a fieldbus, with the velocity loop in the
# drive (cyclic synchronous velocity) at the 1 kHz and with the gains of ../servo_axis.yaml.
/**:
  ros__parameters:
    rates:
      base_tick_hz: 250         # [Hz] the position-control cycle on the fieldbus: 4 ms, as a CNC's IPO/position cycle
      control_hz: 250           # [Hz]
      setpoint_hz: 250          # [Hz]
      monitor_hz: 250           # [Hz]
      clock_hz: 50              # [Hz] divides the 250 Hz base tick
      joint_states_hz: 50       # [Hz]
      plant_substeps: 40        # h = 0.1 ms, the plant step of the 1 kHz file
      command_delay_ticks: 1    # [periods] the drive's transport delay: the command of state k acts over period k + 1 (4 ms of round trip)
      command_watchdog_ticks: 25   # [periods] 100 ms of missed slots in a row: safe state (an EtherCAT SM watchdog's default)
      drive_velocity_loop_hz: 1000   # [Hz] the drive closes the velocity loop (controller.k_p, k_i as tuned at 1 kHz); the NC sends speed setpoints
    ros:
      realtime_priority: 50     # SCHED_FIFO for the critical path (the container, or plant, controller, generator), as ros2_control's thread_priority
    monitor:
      # [m] the tunnel of this profile's reference cycle (604 um: the 4 ms cycle with d = 1 lags more than the 1 kHz file), set as in ../servo_axis.yaml:
      # 1.5 x the deviation of the fastest correct move, rounded up
      tolerance: 1.0e-3
