"""The wire contract between `vlatime serve` and the live client: openpi's
websocket protocol, extended.

Frames are msgpack-numpy (openpi-client's encoding), binary, one request or
reply each; errors are text frames (`error: ...`) and the connection keeps
serving. On connect the server sends one metadata frame (`server`, `model`,
`preset`, `chunk`, `action_dim`, `denoise_steps`, `lanes`, `pid`, ...; and
`batching`, its policy, where it batches connections' pieces).
`GET /healthz` answers 200 once the model is built and every job warmed up.

A request holding only openpi's LIBERO keys is a plain chunk request, answered
`{"actions": (chunk, action_dim), "server_timing": {"infer_ms"}}` and nothing
else, so the stock openpi client and `ActionChunkBroker` work unchanged.
vlatime's client adds the namespaced keys below to ask for a job:

- `chunk` (default): observe (vision share, then the language-model prefix
  pass), then `STEPS` Euler steps; one reply frame with the actions. With
  `PREV` and `FROZEN`, the chunk's first `FROZEN` actions are that prefix,
  held clean through the steps (training-time RTC's action conditioning);
- `guided_chunk`: observe, then RTC guided steps pulling towards `PREV`;
- `stream` (StreamingVLA): sequential per connection; observe, then `H` AFM
  forwards, one frame per action as soon as it exists (`index` 0..H-1, no end
  marker). With `GATE`, the vision share and the saliency predictor's head run
  first; a predicted change above eta is answered by one
  `{"norm_exceeded": true, SALIENCY: ...}` frame, else the prefix pass reuses
  the embeddings and the stream follows (its first frame carries `SALIENCY`);
- `post` / `get_actions` (lerobot's async server): a mailbox of one per
  `SESSION` with lerobot's filter (`vlatime.simulate.server.Mailbox`); a
  get_actions long-polls, runs the observation it takes, answers no sooner
  than `INFERENCE_LATENCY_MS` after it arrived, and names it in `TAKEN`.

Every reply echoes the request's `OBS` and carries `SPANS`, the server's work
for it as `[stage, t0_ns, t1_ns]` with stages `recv`, `lane_wait`, `vision`,
`observe` (the language-model pass only), `predictor`, `generate` (one per
step or forward), plus `RECV_NS` and `SENT_NS`. All stamps are
`time.monotonic_ns()`: client and server share one host, one clock.
"""

LIBERO_KEYS = ("observation/image", "observation/wrist_image", "observation/state", "prompt")

JOB = "vlatime/job"  # chunk | guided_chunk | stream | post | get_actions
JOBS = ("chunk", "guided_chunk", "stream", "post", "get_actions")
OBS = "vlatime/obs"  # the client's observation id (get_actions: a negative ask id), echoed in replies
CAPTURE_NS = "vlatime/capture_ns"  # client monotonic_ns at capture
SENT_NS = "vlatime/sent_ns"  # monotonic_ns when the frame was handed to the socket (both directions)
RECV_NS = "vlatime/recv_ns"  # server monotonic_ns when the request arrived
STEPS = "vlatime/steps"  # denoising steps
H = "vlatime/h"  # actions to stream
GATE = "vlatime/gate"  # {"pending_sum": float32 (k,), "eta": float}: an AEO early observation
SALIENCY = "vlatime/saliency"  # the predicted embedding change's L2 norm, in a gated stream's first reply
PREV = "vlatime/prev"  # guided_chunk, chunk: the previous chunk's left-over, aligned to the new chunk
FROZEN = "vlatime/frozen"  # guided_chunk, chunk: actions fully frozen (d)
OVERLAP = "vlatime/overlap"  # guided_chunk: actions of soft overlap
SESSION = "vlatime/session"  # groups a mailbox client's connections
TIMESTEP = "vlatime/timestep"  # post: the observation's timestep; get_actions reply: the taken one's
MUST_GO = "vlatime/must_go"
TAKEN = "vlatime/taken"  # get_actions reply: the observation that was run
ACCEPTED = "vlatime/accepted"  # post reply
INFERENCE_LATENCY_MS = "vlatime/inference_latency_ms"
SPANS = "vlatime/spans"  # [[stage, t0_ns, t1_ns], ...] of the server's work for this reply
