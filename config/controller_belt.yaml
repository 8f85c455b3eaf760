# The controller for the paper's own rig (config/rig_belt.yaml): two_mass acting through the motor
# and the belt (control/two_mass.py), with the belt-drive settings of the closed-loop study
# (stickslip_ros.tools.control_study SETTINGS['belt drive']): the moved mass includes the 1 kg drive
# (two_mass.drive_mass), the other modes' gains keep their loops below the 25 Hz belt resonance, and
# there is no steady belt pull to cancel. Everything else is config/controller.yaml.
/**/controller:   # the node named controller in any namespace
  ros__parameters:
    mode: two_mass    # the belt-tension cascade with the break-away endgame, on the motor only
    enabled: true    # false: publish no effort_command and hold (another node, e.g. identification, owns the actuator)
    rig_node: rig    # the rig whose actuator and drive.mode the mode must fit (its parameter services, /parameter_events); '' not checked
    claim_grace: 1.0    # wall time another commander may take to show: the actuator taken once the rig has been in the graph this long with no other effort_command publisher, zero force until a look one ownership period later finds none; 0 at once (one process) [s]
    rate_hz: 1000.0    # sample rate the discrete laws are designed for (the rig rate) [Hz]
    effort_limit: 50.0    # largest force commanded [N]
    mass: 6.0    # moved mass: the 5 kg carriage and the 1 kg drive on the belt [kg]
    measurement_timeout: 0.1    # zero force when no joint_states came for this long [s]
    belt_compensation: false    # the free drive leaves no steady belt pull to cancel
    bumpless_time: 0.05    # time constant that fades out the force step of a mode switch [s]
    publish_decimation: 1    # publish tracking_error, friction_compensation and reference_state on one answered sample in this many (effort_command on every one)
    loop_priority: 40    # SCHED_FIFO priority asked for every thread of the controller_node process (its callbacks' and the middleware's) in real time where the OS permits it, below the rig's sampling thread; 0 keeps normal priority; none under use_sim_time
    gains:
      kp: 10000.0    # proportional gain, below the belt resonance [N/m]
      ki: 50000.0    # integral gain [N/(m s)]
      kd: 340.0    # derivative gain, on the measured speed [N s/m]
      derivative_cutoff: 150.0    # cutoff of the first-order filter on the measured speed [Hz]
      deadband: 2.5e-06    # position errors up to this are not integrated (half a count: only a zero reading of the 5 um transducer is in position); 0 turns it off [m]
      reset_on_crossing: true    # zero the integral when the error changes sign (Clegg reset): the force stored while stuck does not push the carriage on past the target
      deadband_release: 0.1    # time constant at which the integral decays inside the deadband (its stored force only makes the carriage creep); 0 keeps it [s]
    feedforward:
      smooth_velocity: 5.0e-05    # speed scale of the tanh that replaces sign(v) in the friction feed-forward [m/s]
      friction_gain: 1.0    # share of the modelled friction fed forward
      inertia_gain: 1.0    # share of mass times desired acceleration fed forward
    trajectory:
      max_velocity: 0.05    # largest desired speed of a move (a joint_trajectory faster is refused) [m/s]
      max_acceleration: 0.5    # largest desired acceleration of a move (a joint_trajectory beyond it is refused) [m/s^2]
      position_min: -0.2    # lowest reference or trajectory position accepted (the rig's soft travel limit) [m]
      position_max: 0.2    # highest reference or trajectory position accepted (the rig's soft travel limit) [m]
      same_target: 2.5e-06    # a reference within this of the target followed is the same target: re-sent (a streaming setpoint), it changes nothing (half a count) [m]
      max_points: 1000    # most points a joint_trajectory may have
    friction:
      model: lugre    # friction model
      coulomb: 8.0    # kinetic (Coulomb) friction Fc [N]
      static: 10.0    # static friction (break-away) Fs [N]
      stribeck_velocity: 0.0002    # Stribeck velocity vs [m/s]
      stribeck_exponent: 2.0    # Stribeck exponent delta
      viscous: 3.0    # viscous friction sigma2 [N s/m]
      sigma0: 30000000.0    # LuGre bristle stiffness sigma0 [N/m]
      sigma1: 2500.0    # LuGre bristle damping sigma1 [N s/m]
      ripple_amplitude: 0.0    # relative friction variation along the travel (0.1 = +-10%)
      ripple_period: 0.01    # period of the friction ripple along the travel [m]
      normal_force: 50.0    # normal load on the contact N [N]
      normal_force_nominal: 50.0    # normal load N0 at which coulomb and static are given [N]
    belt:
      stiffness: 20000.0    # belt stiffness k [N/m]
      damping: 60.0    # belt damping c1 [N s/m]
    smc:
      surface_bandwidth: 10.0    # lambda of the sliding surface, below the belt resonance [1/s]
      reaching_rate: 10.0    # reaching rate [1/s]
      switching_gain: 20.0    # force of the switching term, above the friction it rejects [N]
      boundary_layer: 0.005    # boundary layer of the switching term [m/s]
      use_model: true    # add the nominal-model equivalent control m (a_des + lambda de/dt)
      integral_gain: 50000.0    # integral gain of the sliding law [N/(m s)]
    adaptive:
      taps: 4    # FIR length per reference channel
      step_size: 0.02    # NLMS step size mu (0 < mu < 2)
      leakage: 1.0e-05    # coefficient leakage rho per sample
      coefficient_limit: 50.0    # bound on each FIR coefficient [N]
      regularization: 1.0e-11    # delta: bounds the NLMS step when the filtered reference fades (slow or steady motion, which the loop integral rejects anyway) [m^2/N^2]
    active_damping:
      margin: 0.2    # relative margin of A_c(alpha) over the operating A (covers the Stribeck rise near zero speed that the sudden-drop theory leaves out)
      gain: 0.0    # fixed added damping c_a; 0 selects the optimum from the theory [N s/m]
      max_gain: 5000.0    # ceiling of the optimum added damping (slow drive speeds) [N s/m]
      min_velocity: 1.0e-05    # drive speed floor for the optimum gain [m/s]
      use_accelerometer: true    # fuse the accelerometer into the carriage speed estimate
      observer_bandwidth: 50.0    # bandwidth of the carriage speed observer [Hz]
      auto: false    # true: switch to active_damping on stick-slip (drive_velocity, actuator on the carriage)
    two_mass:
      drive_mass: 1.0    # drive mass md of the model (motor and pulley reflected to the belt); the carriage is mass minus this [kg]
      drive_damping: 5.0    # drive viscous damping bd of the model [N s/m]
      inner_bandwidth: 60.0    # bandwidth of the belt-tension loop on the drive mass [Hz]
      inner_damping: 1.0    # damping ratio of the belt-tension loop
      drive_observer_bandwidth: 150.0    # bandwidth of the drive speed observer [Hz]
      outer_bandwidth: 10.0    # bandwidth of the carriage loop during a move [Hz]
      outer_damping: 0.8    # damping ratio of the carriage loop
      breakaway_acceleration: 0.08    # carriage acceleration toward the target that, two samples in a row, is a break-away (well above the accelerometer noise) [m/s^2]
      window: 0.015    # time over which the reading error is averaged before a correction [s]
      settle_time: 0.007    # quiet accelerometer time after which the carriage stands [s]
      tolerance: 2.5e-06    # mean error beyond which the endgame corrects (half a count) [m]
      wind_start: 0.5    # tension a correction starts from, as a share of the break-away force
      wind_rate: 400.0    # rate at which the belt is wound up toward break-away [N/s]
      wind_max: 1.6    # tension (share of the break-away force) at which a correction gives up
      coast_time: 0.05    # longest the tension is held after a break-away before the release (a break-away the carriage did not follow) [s]
      stop_time: 0.015    # initial stopping time after the release (learned per machine) [s]
      learning_rate: 0.5    # share of each step's measured stopping time and break-away force taken into the estimates
