"""The lab's protocols on the rig: work loops, tetanus, force-frequency, force-velocity, impedance.

Each protocol is a plain function returning a frozen result with ``to_dict()``
(the lab's units: mm, mN, J, W) and ``.plot()``; everything a command prints is
computed here.

* :mod:`.trains` - the lab's train rule (floor(f T) pulses) and the work loop's train per cycle;
* :mod:`.lab_units` - m -> mm and N -> mN, in one place;
* :mod:`.lever_run` - a length program on the lever, the muscle's variants included;
* :mod:`.lever_servo` - the lever's bandwidth: a critically damped servo between the
  commanded length and the muscle's (``lever_bandwidth_hz``);
* :mod:`.recordings` - the lever protocols' runs as rig Recordings (their results'
  ``recording``/``recordings``);
* :mod:`.workloop` - the work loop: work and net power per cycle, the closed-form reference;
* :mod:`.timing` - workloopR's isometric timing table, on arrays;
* :mod:`.isometric` - the tetanus and the force-frequency curve (isometric model);
* :mod:`.sigmoid` - the force-frequency sigmoid, only where the curve saturates;
* :mod:`.drawing` - the standard figures;
* :mod:`.forcevelocity` - isovelocity ramps and isotonic quick releases (the force-velocity
  curve);
* :mod:`.hill` - Hill's hyperbola, fitted only where meaningful;
* :mod:`.fv_checks` - the force-velocity and impedance protocols' checks, before work;
* :mod:`.impedance` - the dynamic stiffness from a multisine length perturbation;
* :mod:`.hx_fit` - ki, kp and B fitted to the dynamic stiffness (Hx);
* :mod:`.fv_drawing` - the force-velocity and impedance figures;
* :mod:`.ddf_program` - a ``.ddf`` protocol array's events on the sample grid (DMC's timing);
* :mod:`.trial` - one trial for ``rig analyze`` (a ``.ddf``, a rig recording, a lab CSV), in SI;
* :mod:`.trial_csv` - a lab's CSV trial (time, length, force, stimulus columns);
* :mod:`.cycles` - work-loop cycles of a recorded length (workloopR's ``select_cycles``), the
  gear ratio;
* :mod:`.analyze_work` - work and net power per recorded cycle (and workloopR's net power);
* :mod:`.analyze_session` - several trials: workloopR's ``time_correct``, the CSV tables;
* :mod:`.analyze` - ``rig analyze``: the classic analyses on a lab's files
  (``rig.protocols.analyze.analyze``; the module keeps that name, so the function is not
  re-exported here);
* :mod:`.analyze_drawing` - ``rig analyze``'s figure;
* :mod:`.replay` - a lab's ``.ddf`` protocol replayed on the virtual muscle (``rig protocol --from``);
* :mod:`.replay_program` - a ``.ddf`` protocol array as a lever program, on the lever's steps;
* :mod:`.replay_drawing` - the replay's figure: the lab's force and the model's, the lengths.
"""

from rig.protocols.analyze import AnalyzeResult as AnalyzeResult
from rig.protocols.analyze import TrialAnalysis as TrialAnalysis
from rig.protocols.cycles import Cycles as Cycles
from rig.protocols.cycles import gear_ratio_correct as gear_ratio_correct
from rig.protocols.cycles import select_cycles as select_cycles
from rig.protocols.forcevelocity import IsotonicResult as IsotonicResult
from rig.protocols.forcevelocity import IsovelocityResult as IsovelocityResult
from rig.protocols.forcevelocity import isotonic as isotonic
from rig.protocols.forcevelocity import isovelocity as isovelocity
from rig.protocols.hill import Hill as Hill
from rig.protocols.hx_fit import HxFit as HxFit
from rig.protocols.impedance import ImpedanceResult as ImpedanceResult
from rig.protocols.impedance import impedance as impedance
from rig.protocols.isometric import ForceFrequencyResult as ForceFrequencyResult
from rig.protocols.isometric import TetanusResult as TetanusResult
from rig.protocols.isometric import force_frequency as force_frequency
from rig.protocols.isometric import plateau_force as plateau_force
from rig.protocols.isometric import tetanus as tetanus
from rig.protocols.sigmoid import Sigmoid as Sigmoid
from rig.protocols.sigmoid import fit_sigmoid as fit_sigmoid
from rig.protocols.timing import IsometricTiming as IsometricTiming
from rig.protocols.timing import SetPoint as SetPoint
from rig.protocols.timing import isometric_timing as isometric_timing
from rig.protocols.trains import cycle_offsets as cycle_offsets
from rig.protocols.trial import Trial as Trial
from rig.protocols.trial import load_trial as load_trial
from rig.protocols.trains import cycle_train as cycle_train
from rig.protocols.trains import pulse_count as pulse_count
from rig.protocols.trains import train_times as train_times
from rig.protocols.workloop import WorkLoopResult as WorkLoopResult
from rig.protocols.workloop import workloop as workloop

__all__ = ["ForceFrequencyResult", "IsometricTiming", "SetPoint", "Sigmoid", "TetanusResult",
           "WorkLoopResult", "cycle_offsets", "cycle_train", "fit_sigmoid", "force_frequency",
           "isometric_timing", "plateau_force", "pulse_count", "tetanus", "train_times",
           "workloop",
           # issue 22, part 2: force-velocity and impedance
           "Hill", "HxFit", "ImpedanceResult", "IsotonicResult", "IsovelocityResult",
           "impedance", "isotonic", "isovelocity",
           # issue 23: rig analyze (the function is rig.protocols.analyze.analyze)
           "AnalyzeResult", "Cycles", "Trial", "TrialAnalysis", "gear_ratio_correct",
           "load_trial", "select_cycles"]
