openapi: 3.0.3
info:
  title: partgrasp segmenter protocol
  version: "1"
  description: >
    A language-grounded part segmenter behind HTTP, queried by partgrasp once per episode with the
    wrist camera's point cloud and the episode's prompt. See docs/segmenter-protocol.md.
    Reference server: scripts/segmenter_server.py (Python, standard library + numpy);
    partgrasp's own: `partgrasp serve-segmenter`.
paths:
  /v1/segment:
    post:
      summary: Per-point scores of the named part, one list per prompt.
      requestBody:
        required: true
        content:
          application/json:
            schema:
              $ref: "#/components/schemas/SegmentRequest"
      responses:
        "200":
          description: One score per point per prompt, in request order.
          content:
            application/json:
              schema:
                $ref: "#/components/schemas/SegmentResponse"
        "400":
          description: The request is not the protocol's JSON (missing field, wrong shape, non-finite point).
          content:
            application/json:
              schema:
                $ref: "#/components/schemas/Error"
        "408":
          description: The headers or the body did not arrive within the server's read timeout.
          content:
            application/json:
              schema:
                $ref: "#/components/schemas/Error"
        "413":
          description: The body or the cloud is over the server's limits (bytes, points); the body may be left unread.
          content:
            application/json:
              schema:
                $ref: "#/components/schemas/Error"
        "422":
          description: A prompt cannot be understood (empty, names no part) or cannot be served (no stored embedding and no text encoder installed).
          content:
            application/json:
              schema:
                $ref: "#/components/schemas/Error"
        "500":
          description: The model failed on this input.
          content:
            application/json:
              schema:
                $ref: "#/components/schemas/Error"
        "503":
          description: Not ready (model loading) or busy (every in-flight place taken; see Retry-After); the client retries.
          content:
            application/json:
              schema:
                $ref: "#/components/schemas/Error"
  /v1/health:
    get:
      summary: Liveness and the model's name.
      responses:
        "200":
          description: Ready.
          content:
            application/json:
              schema:
                type: object
                required: [status]
                properties:
                  status:
                    type: string
                    enum: [ok]
                  model:
                    type: string
components:
  schemas:
    Point:
      type: array
      items:
        type: number
        format: float
      minItems: 3
      maxItems: 3
    SegmentRequest:
      type: object
      required: [points, prompts]
      additionalProperties: false
      properties:
        points:
          description: >
            The observed cloud in metres, world frame (z up; the table top is a horizontal plane
            below the object), as the robot's depth camera saw it: one side of the object, with sensor
            noise, holes and possibly a few points of the robot. No normals, colours or ids unless given.
          type: array
          items:
            $ref: "#/components/schemas/Point"
        normals:
          description: Optional unit normals, one per point (partgrasp's client does not send them).
          type: array
          items:
            $ref: "#/components/schemas/Point"
        prompts:
          description: 'One or more prompts, "{part}" or "{part} of a {object}" (e.g. "handle of a mug").'
          type: array
          minItems: 1
          items:
            type: string
    SegmentResponse:
      type: object
      required: [scores]
      properties:
        scores:
          description: >
            scores[i][j] in [0, 1]: how likely point j lies on the part prompts[i] names. partgrasp
            thresholds at settings.remote_segmenter.threshold (0.5). Send probabilities, not logits.
          type: array
          items:
            type: array
            items:
              type: number
              minimum: 0
              maximum: 1
    Error:
      type: object
      required: [error]
      properties:
        error:
          type: string
