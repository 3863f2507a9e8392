"""The learning core (torch, no ROS): IVDAC-mix / IVDAC-sum and the VDAC / fixed-character baselines.

Module map (data flows top to bottom):

* ``algo_config`` one config dataclass per learner family (ModelConfig, MixerConfig, IVDACConfig,
                 ...) and the config/algorithms/ loader; ``config``: TrainConfig (a run)
* ``networks``   per-agent trunks (GRU 64 / MLP), needs MLP, per-kind parameter groups
* ``acting``     Actor: the one obs -> (action, needs weights, hidden) path (trainer + agent_node)
* ``mixers``     sum (Eq. tot_state_value_net) and monotonic QMIX-style mixer (Eq. ivdac_mix_loss)
* ``targets``    n-step / TD(lambda) returns with exact terminal/padding masks (Eq. y_t)
* ``learners/``  the LEARNERS registry; ``ivdac``: the IVDAC update (reward Eq. reward, V_i Eq.
                 state_value_net, critic, actor Eq. action_grd / adv, needs Eq. needs_grd);
                 ``ia2c``, ``coma``, ``value`` (VDN / QMIX), ``mappo``: the baselines
* ``episodes``   the learner's Batch layout, BatchBuffer (the one padding code), live-robot mask,
                 EpisodeStats (the metrics both trainers log)
* ``runner``     in-process / worker-process arenas, batched episode collection -> Batch
* ``training_state`` one run's state for both trainers (fast and central_trainer): fresh actor,
                 actor spec, checkpoint schema, counters, resume / warm start
* ``checkpoint`` atomic checkpoint files, weight blobs (magic, format, version, sha256) + errors
* ``deploy/``    what leaves the trainer: ``blobs`` (the signed frame), ``onnx_export``
                 (``ivrl_export``), ``onnx_policy`` (the torch-free ONNX Runtime backend)
* ``metrics``    CSV / TensorBoard logs, learning-curve and needs-weight plots
* ``train``      the fast trainer and its CLI (``python -m ivrl_ros.learning.train``,
                 console ``ivrl_train``)
* ``evaluate``   greedy re-evaluation of a checkpoint (200 episodes by default)
* ``report``     results tables and combined plots over many runs
* ``team_report`` the ROS team run's episodes CSV, metrics, learning curve and episode GIF
"""
