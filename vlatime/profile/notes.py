"""What a measured profile says, in its notes, about how its stages were timed."""

TRANSPORT_NOTE = (
    "Transport is not measured (openpi-client not installed or not requested): constant 0 ms, "
    "as when policy and robot share one process; set it from a network measurement for a remote server."
)
TRANSPORT_MEASURED_NOTE = (
    "Transport: half the round trip of one LIBERO-style observation (two 224x224 uint8 images, state, prompt) "
    "sent with openpi-client's WebsocketClientPolicy (msgpack-numpy over a websocket) to a policy-server process "
    "on 127.0.0.1 that answers with a {chunk}x7 action chunk at once; no policy compute and no real network "
    "included (add a remote link's latency on top)."
)
PREDICTOR_NOTE = (
    "Predictor: the saliency predictor's head alone, on the first image's vision embedding observe computed; "
    "observe_vision: preprocessing and the vision encoder on every image, what an early observation pays before "
    "its gate. A gated early observation costs observe_vision + predictor, and the rest of observe only if it passes."
)
EXECUTE_LIFT_NOTE = (
    "Execute: wall time of robosuite 1.5 Lift env.step (Panda, OSC_POSE via BASIC, control_freq 20) "
    "with rendering OFF; raw_samples.execute_with_cameras has env.step with both 224x224 cameras "
    "(agentview, robot0_eye_in_hand) rendered inside it (MUJOCO_GL={renderer}). "
)
OBSERVE_RENDER_NOTE = "Observe includes capturing both cameras (offscreen, MUJOCO_GL={renderer}) and preprocessing."
OBSERVE_FIXED_NOTE = (
    "Observe: two fixed 224x224 camera frames (--cameras fixed: no capture, as the runtime's client sends), "
    "preprocessing and the prefix pass."
)
EXECUTE_NONE_NOTE = (
    "Execute: no simulator (--env none): constant one control period (50 ms at 20 Hz), as on a real robot. "
    "Observe: synthetic 224x224 camera frames (no capture), preprocessing and the prefix pass."
)
BATCH_NOTE = (
    "Batch curves (stages.batch, --batch {sizes}): each model stage timed as one pass over B robots at once "
    "(B synthetic observations with fixed 224x224 frames and no capture, B KV caches from their batched prefix "
    "pass, B members' action tokens in lockstep), with the stages' samples and warm-up; raw samples as stage@B<B>."
)
