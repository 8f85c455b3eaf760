# The paper's own rig (Dragan & Hagiu, BALKANTRIB'05, Fig. 5): the DC motor drives the carriage
# through the belt and is the only actuator; the drive is a 1 kg mass on the belt pushed by the
# motor force (effort_command), not a speed source. Everything else is config/rig.yaml. Use with
# config/controller_belt.yaml (mode two_mass: a belt-tension loop on the motor and a break-away
# endgame; doc/results.md has its figures beside the other modes').
/**/rig:   # the node named rig in any namespace (-r __ns:=/left)
  ros__parameters:
    backend: sim            # sim (simulated plant), serial (I/O board), nidaqmx (NI DAQ): README, Hardware
    rate_hz: 1000.0         # the paper's NI DAQ loop, about 1 kHz
    lockstep: false         # true: publish /clock and wait for each command (sim only)
    lockstep_start: commander  # lockstep: hold at t = 0 until a commander hears the samples (the same run every time); free: run free until then
    loop: thread            # real time: a sampling thread at absolute deadlines; timer: the executor timer (baseline)
    loop_priority: 50       # SCHED_FIFO priority of the sampling thread and the process's other threads where permitted; 0: normal priority
    actuator: drive         # the motor force on the belt drive: the only actuator (the servo case)
    command_timeout: 0.1    # s; a 100-sample silence is a dead controller
    publish_decimation: 1    # publish friction_force on one sample in this many (the sample topics on every one)
    carriage:
      mass: 5.0             # kg; "a carriage of a few kg" on a linear bearing
      travel_min: -0.25     # m; rigid end stops of a 0.5 m guide
      travel_max: 0.25
    belt:
      stiffness: 20000.0    # N/m; a long toothed belt: omega0 = sqrt(k/m) = 63 rad/s (10 Hz)
      damping: 60.0         # N s/m; belt damping c1, with friction.viscous gives alpha ~ 0.1
    drive:
      mode: force           # the motor force moves the drive mass, the belt pulls the carriage
      mass: 1.0             # kg; motor rotor and pulley inertia reflected to the belt
      damping: 5.0          # N s/m; motor bearings and back-EMF at the amplifier
    friction:
      model: lugre
      coulomb: 8.0          # N; kinetic friction Fc, mu ~ 0.16 under the 50 N normal load
      static: 10.0          # N; break-away Fs: dF = Fs - Fc = 2 N drives the stick-slip
      stribeck_velocity: 0.0002   # m/s; 12 mm/min, well below the slip speeds (mm/s)
      stribeck_exponent: 2.0      # Gaussian Stribeck curve
      viscous: 3.0          # N s/m; sigma2, small for a dry/mixed contact
      sigma0: 30000000.0    # N/m; bristle stiffness: 0.3 um pre-sliding at Fs, so LuGre breaks
                            # away within 1.5% of the paper's stiction model (test_plant)
      sigma1: 2500.0        # N s/m; bristle damping, 0.1 of critical: 2*0.1*sqrt(sigma0*m)
      ripple_amplitude: 0.0 # friction variation along the travel (fraction); off by default
      ripple_period: 0.01   # m
      normal_force: 50.0    # N; the load the friction levels were measured at
      normal_force_nominal: 50.0
    sensor:
      position_resolution: 0.000005  # m; the paper's 5 um linear displacement transducer
      drive_resolution: 0.000005     # m; the drive's position encoder, one count at the belt
      position_noise: 0.000001       # m; 1 um electrical noise before quantisation
      acceleration_noise: 0.01       # m/s^2; piezoelectric accelerometer noise floor
      velocity_bandwidth: 50.0       # Hz; speed observer fusing transducer and accelerometer
    limits:
      max_effort: 50.0      # N; actuator amplifier limit
      position_min: -0.2    # m; soft travel limits inside the end stops
      position_max: 0.2
      max_drive_velocity: 0.2   # m/s
    sim:
      max_substep: 0.00004  # s; integrator sub-step (0.02% period error against Radau)
      seed: 0
    serial:
      port: /dev/ttyACM0    # serial device of the board
      baud: 921600    # baud rate (ignored by USB CDC boards) [bit/s]
      timeout: 0.05    # no valid sample for this long is a stalled link: zero force, ERROR [s]
      reconnect_period: 0.5    # how often a lost port is reopened [s]
      max_bad_frames: 10    # corrupt frames per second above which the link is faulty: zero force, ERROR
    daq:
      device: Dev1    # NI-DAQmx device name
      effort_channel: ao0    # analog output to the actuator amplifier
      volts_per_newton: 0.2    # amplifier input per newton of actuator force [V/N]
      max_volts: 10.0    # limit of the actuator analog output [V]
      drive_channel: ''    # analog output to the drive speed controller; empty: none
      volts_per_mps: 50.0    # drive speed controller input per m/s [V/(m/s)]
      position_channel: ai0    # analog input of the linear position transducer
      meters_per_volt: 0.01    # transducer scale [m/V]
      drive_position_channel: ''    # analog input of the drive position; empty: integrate the commanded drive speed
      accel_channel: ai1    # IEPE analog input of the accelerometer
      accel_sensitivity: 0.0102    # accelerometer sensitivity (100 mV/g) [V/(m/s^2)]
      iepe_current: 0.004    # IEPE excitation current [A]
      encoder_counter: ''    # counter input of an optional linear encoder (replaces the transducer); empty: none
      encoder_meters_per_count: 5.0e-06    # encoder count size [m]
