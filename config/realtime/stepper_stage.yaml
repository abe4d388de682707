# Realtime profile of the stepper stage: applied over ../stepper_stage.yaml when the suite runs
# on the wall clock, as a second --params-file (see realtime/servo_axis.yaml). The 10 kHz
# sampling of the file does not hold in rclpy on a 2-core machine; a 5 ms fieldbus cycle
# does, and at the paper's 200 Hz pulse rate every pulse falls on a cycle (t_start 10 ms =
# 2 cycles), so the driver switches its phases on the pulse's own period. The plant steps at
# 0.1 ms inside the cycle, as in the file.
/**:
  ros__parameters:
    rates:
      base_tick_hz: 200         # [Hz] 5 ms cycle: one pulse per cycle at setpoint.frequency 200 Hz
      control_hz: 200           # [Hz]
      setpoint_hz: 200          # [Hz]
      monitor_hz: 200           # [Hz]
      clock_hz: 50              # [Hz]
      joint_states_hz: 50       # [Hz]
      plant_substeps: 50        # h = 0.1 ms
      command_delay_ticks: 1    # [periods] transport delay: the phase voltages of pulse k switch one cycle later
      command_watchdog_ticks: 20   # [periods] 100 ms of missed slots in a row: safe state (phases off)
    ros:
      realtime_priority: 50     # SCHED_FIFO for the critical path
    monitor:
      # [m] the tunnel of this profile's reference cycle (13.3 um at one pulse per 5 ms cycle), set as in ../stepper_stage.yaml:
      # 1.5 x the deviation of the fastest correct move, rounded up
      tolerance: 20.0e-6
