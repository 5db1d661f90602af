openapi: 3.0.3
info:
  title: partgrasp grasp protocol
  version: "1"
  description: >
    A grasp generator behind HTTP, asked by partgrasp once per episode (and once more for its fallback
    pass when none of the first grasps could be planned) with what the robot has: the wrist camera's
    point cloud and depth image, the segmenter's mask, the camera pose, the table height, the robot and
    its gripper. See docs/grasp-protocol.md. Reference server: scripts/grasp_server.py (Python, standard
    library + numpy); partgrasp's own built-in generators: `partgrasp serve-grasps SCENARIO`.
paths:
  /v1/grasps:
    post:
      summary: Ranked grasps on the masked points, best first.
      requestBody:
        required: true
        content:
          application/json:
            schema:
              $ref: "#/components/schemas/GraspRequest"
      responses:
        "200":
          description: The grasps, best first (an empty list is a valid answer — no grasp found).
          content:
            application/json:
              schema:
                $ref: "#/components/schemas/GraspAnswer"
        "400":
          description: Not the protocol's JSON (missing field, wrong shape, mask length, non-finite number, depth size).
          content:
            application/json:
              schema:
                $ref: "#/components/schemas/Error"
        "413":
          description: The body is over the server's limit.
          content:
            application/json:
              schema:
                $ref: "#/components/schemas/Error"
        "422":
          description: Understood but not servable (another protocol version, a robot or gripper the server does not know).
          content:
            application/json:
              schema:
                $ref: "#/components/schemas/Error"
        "500":
          description: The generator failed on this request.
          content:
            application/json:
              schema:
                $ref: "#/components/schemas/Error"
        "503":
          description: Busy; retry after the Retry-After header's seconds.
          content:
            application/json:
              schema:
                $ref: "#/components/schemas/Error"
  /v1/health:
    get:
      summary: Liveness and what the server serves.
      responses:
        "200":
          description: Serving.
          content:
            application/json:
              schema:
                type: object
                required: [status, protocol]
                properties:
                  status: { type: string, enum: [ok] }
                  protocol: { type: integer, enum: [1] }
components:
  schemas:
    Pose:
      description: A rigid transform as [x, y, z, qx, qy, qz, qw] (metres; unit quaternion, scalar last).
      type: array
      items: { type: number }
      minItems: 7
      maxItems: 7
    Vec3:
      type: array
      items: { type: number }
      minItems: 3
      maxItems: 3
    Gripper:
      oneOf:
        - type: object
          required: [kind, max_width]
          properties:
            kind: { type: string, enum: [parallel_jaw] }
            max_width: { type: number, description: "Widest opening (m). The TCP's z axis is the approach, its y axis the closing direction." }
        - type: object
          required: [kind, joint_names, preshapes]
          properties:
            kind: { type: string, enum: [dexterous] }
            joint_names: { type: array, items: { type: string }, description: "Order of a grasp's joint vectors (the whole robot; the arm's entries are ignored)." }
            preshapes: { type: array, items: { type: string } }
    GraspRequest:
      type: object
      required: [version, robot, gripper, pass, points, mask, viewpoint, table_height, seed]
      properties:
        version: { type: integer, enum: [1] }
        robot: { type: string, example: franka_panda }
        gripper: { $ref: "#/components/schemas/Gripper" }
        pass: { type: string, enum: [first, fallback], description: "fallback: more grasps from poses the first pass did not try." }
        points: { type: array, items: { $ref: "#/components/schemas/Vec3" }, description: "The observed cloud, world frame, metres, z up." }
        mask: { type: array, items: { type: boolean }, description: "One entry per point: the segmenter's mask of the prompt's part." }
        viewpoint: { $ref: "#/components/schemas/Vec3" }
        table_height: { type: number, description: "The table top's world z (m)." }
        seed: { type: integer, format: int64, minimum: 0, description: "For a generator that samples: the same seed gives the same answer." }
        view:
          type: object
          nullable: true
          required: [world_from_camera, intrinsics, depth_f32le_base64]
          properties:
            world_from_camera: { $ref: "#/components/schemas/Pose" }
            intrinsics:
              type: object
              required: [width, height, fx, fy, cx, cy]
              properties:
                width: { type: integer }
                height: { type: integer }
                fx: { type: number }
                fy: { type: number }
                cx: { type: number }
                cy: { type: number }
            depth_f32le_base64: { type: string, format: byte, description: "Row-major depth along the optical axis (m, 0 = none), little-endian float32." }
    Grasp:
      type: object
      required: [pose, width, score]
      properties:
        pose: { $ref: "#/components/schemas/Pose" }
        width: { type: number, description: "The opening to close from (m); 0 for a hand." }
        score: { type: number }
        contacts: { type: array, items: { $ref: "#/components/schemas/Vec3" }, minItems: 2, maxItems: 2 }
        hand:
          type: object
          required: [preshape, open, grasp, closed, approach]
          properties:
            preshape: { type: string }
            open: { type: array, items: { type: number } }
            grasp: { type: array, items: { type: number } }
            closed: { type: array, items: { type: number } }
            approach: { $ref: "#/components/schemas/Vec3" }
    GraspAnswer:
      type: object
      required: [generator, grasps]
      properties:
        generator: { type: string, description: "The generator's name (shown in a record's no_grasp detail)." }
        grasps: { type: array, items: { $ref: "#/components/schemas/Grasp" } }
    Error:
      type: object
      required: [error]
      properties:
        error: { type: string }
