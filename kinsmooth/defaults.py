"""Default values and names of the planner's options, in one module that imports nothing.

The modules that use them re-export them (``kinsmooth.tracker.DEFAULT_STEP``, ...); the command line reads
them from here to build its parser and ``--help`` without loading the numerics.
"""

#: The paper's step |h| in path-parameter units (its tables'); a run's default step is the path's own
#: (:meth:`kinsmooth.path.Path.default_step`).
DEFAULT_STEP = 0.0005
#: The tracker stops when the smallest singular value of the (reduced) task Jacobian drops below this
#: [task units per rad or m].
DEFAULT_SINGULAR_TOL = 1e-2
#: A joint closer than this to a limit counts as held there [rad or m].
DEFAULT_LIMIT_TOL = 1e-3
#: Task kinds: planar and spatial position, full pose, position plus one tool axis.
TASK_KINDS = ("xy", "xyz", "pose", "axis")
#: Axes of the end-effector frame that the ``axis`` task can hold.
TOOL_AXES = ("x", "y", "z")
#: Costs of a run the start search can minimise, and the default one.
COSTS = ("start", "checkpoints", "path", "margin", "clearance")
DEFAULT_COST = "checkpoints"
#: Default number of checkpoints of the ``checkpoints`` cost (both ends of the path included).
DEFAULT_CHECKPOINTS = 5
#: Steps between the rows of a printed trace table (``--every``; steps 0-3 and the last two are shown too).
TRACE_EVERY = 50
#: Address the live replay's servers listen on by default: this machine only.
DEFAULT_HOST = "127.0.0.1"
#: Default number of IK samples per sample point of a reconfiguration plan (``--reconfigure-samples``).
DEFAULT_RECONFIGURE_SAMPLES = 8
#: Default number of candidate starts.
DEFAULT_CANDIDATES = 64
#: Default budget of tracked runs for the refinement.
DEFAULT_REFINE_EVALUATIONS = 60

#: Default sampling rate of a time law [Hz].
DEFAULT_RATE = 250.0
#: Interpolations of the waypoints' positions (:meth:`kinsmooth.path.Path.with_interpolation`).
INTERPOLATIONS = ("spline", "linear")
#: Default bounds of the end-effector motion per tracker step (:meth:`kinsmooth.path.Path.default_step`):
#: displacement [m] and rotation [deg].
DEFAULT_MAX_DISPLACEMENT = 5e-4
DEFAULT_MAX_ROTATION_DEG = 0.2
#: Default distance from a waypoint along each segment where its corner blend starts [m] (``linear``).
DEFAULT_BLEND = 0.002
#: Default smallest clearance from every joint limit the refined start's trajectory keeps: revolute joints
#: [rad] and prismatic joints [m] (``--min-margin``; 0 reproduces the paper's Table 6).
DEFAULT_MIN_MARGIN = 0.02
DEFAULT_MIN_MARGIN_PRISMATIC = 0.002
