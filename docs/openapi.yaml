openapi: 3.1.0
info:
  title: islc serve — the intersection manager
  version: "1"
  summary: Admits vehicles on the routes of an ISL file, one request at a time, against the reservations already made.
  description: |
    The HTTP + JSON API of `islc serve FILE` (the guide: `docs/src/commands/serve.md` and `docs/src/api.md`). Every `vehicle`
    declaration of `FILE` is a route. One manager serves one intersection; several are served by
    one manager each, behind a reverse proxy that maps a path prefix to each (the guide's "Several
    intersections"). Times are seconds on the clients' clock: the manager keeps
    no clock of its own, and time goes forward only (a request earlier than the latest time
    already answered is refused with `time-backwards`).

    Requests (`POST /requests`) and cancellations (`DELETE /reservations/{id}`) go to a single
    admission worker, in the order they reach it: that order is the admission order (`seq`).
    A request that needs a solve waits for it on a solver thread while the worker answers the
    requests after it; meanwhile a provisional hold (its route's corridor without reservations over the horizon)
    stands for it (`POST /requests`). The read-only endpoints are answered by the HTTP worker
    threads from the state published after each decision.

    Authentication: started with a token (`--token-file FILE` or `ISLC_TOKEN`), the manager
    requires `Authorization: Bearer <token>` on the two operations that change reservations,
    `POST /requests` and `DELETE /reservations/{id}`; without it, or with another token, they
    are answered `401 unauthorized` (with a `WWW-Authenticate: Bearer` header) before their body
    is read. The read-only operations never need it. Without a token the manager listens on
    loopback only (it refuses a `--listen` address beyond this machine), and any local process
    may request and cancel. There is no TLS: beyond one machine, put the manager behind a
    TLS-terminating proxy, or the token crosses the network in clear text.

    Every error is a JSON `Error` body with a 4xx or 5xx status; the codes an operation can give
    are listed under each of its error responses (`x-error-codes`). A path that is not one of
    these is `404 not-found`; a method not listed for a path is `405 method-not-allowed`. Query
    strings are ignored. Request bodies are read as JSON whatever their `Content-Type`.

    This file is kept true by `tests/serve_e2e.rs` (`the_openapi_file_describes_the_live_api`):
    its operations are the server's dispatch table (`src/serve/http.rs`, `ENDPOINTS`), its
    examples validate against its schemas, and a live server's answers validate against them.
  license:
    name: see the repository
servers:
  - url: http://127.0.0.1:7878
    description: the default `--listen` address
paths:
  /health:
    get:
      operationId: health
      summary: Whether the manager is still loading its routes' offline tubes, or ready.
      responses:
        "200":
          description: |
            `loading` while the offline tubes are loaded or computed (requests get
            `503 loading` meanwhile), then `ready`.
          content:
            application/json:
              schema:
                $ref: "#/components/schemas/Health"
              examples:
                ready:
                  value:
                    status: ready
                    progress: null
                    active_reservations: 2
                    pending_requests: 1
                    latest: 1.3
                    answered_since_start: 6
                loading:
                  value:
                    status: loading
                    progress:
                      done: 1
                      total: 3
                      current: V2
  /routes:
    get:
      operationId: routes
      summary: The routes (the file's vehicles), the sampling they share and the scenario key.
      responses:
        "200":
          description: The routes, in declaration order.
          content:
            application/json:
              schema:
                $ref: "#/components/schemas/Routes"
              examples:
                crossing_2d:
                  value:
                    routes:
                      - name: A
                        model: single_integrator
                        footprint: 0.0
                        departure: within 1 s of earliest (min 3 samples)
                        arrival: within 1 s of earliest (min 3 samples)
                      - name: B
                        model: single_integrator
                        footprint: 0.0
                        departure: in [0 s, 3 s]
                        arrival: within 1 s of earliest (min 3 samples)
                    samples: 26
                    step: 0.2
                    horizon: 5.0
                    scenario: c056037f03c310d613fadf698ab252caf9fae618def83a394925b7881661155a
  /requests:
    post:
      operationId: request
      security:
        - bearer: []
        - {}
      summary: Ask for a route at an earliest departure time; admitted (a reservation) or refused.
      description: |
        Decided at the lowest priority, below every active reservation. An admission becomes a
        reservation until its arrival window ends or it is cancelled. A refusal carries the
        verdict's `reason` and, when the search finds one within `--suggest-within`, the earliest
        later departure that would be admitted now (`suggested_departure`; it reserves nothing).
        The answer is written to the database before it is sent. A request repeated with the id
        of an answered one (same route and time) gets that answer again; another request under
        that id is `409 id-conflict`.

        Order and waiting: a request takes its place in the admission order (`seq`) when it
        reaches the admission worker, and is decided against every active reservation before
        it. One that the fast path admits (or the situation cache decides) is answered at once.
        One that needs a solve waits for it; solves run one at a time, in the admission order,
        on a thread of their own, so the requests after it are answered meanwhile. Until its
        answer a provisional hold stands for it: its route's corridor without reservations with
        both windows widened to the horizon, which contains whatever corridor the solve admits (the
        manager checks that it does, and refuses the request if not). A later request is
        admitted at once only if the fast path finds its whole corridor clear of every
        reservation and hold; otherwise it waits too, and its solve sees the final corridors
        of the requests before it. So any two admitted vehicles are kept apart in the order of
        their `seq`, whichever answer came first; `seq` is not the order of the answers.
        Without `Prefer: respond-async` the response comes when the request is decided; with
        it, a request that waits is answered `202` at once with `Location: /requests/{id}`,
        where its answer is polled (`GET /requests/{id}`). `--inline-solves` decides every
        request in turn instead, holding the queue during each solve.

        The reservation contract: an admitted vehicle may depart at any output sample of its
        `departure` window, from an entry state inside its corridor, wait at its entry as its
        model allows, obey its `always` rules, and reach its exit inside its `arrival` window;
        anything its model and rules allow in between is reserved for it, and later requests
        are decided against exactly that. Every reported departure sample has entry states in
        the corridor from which the arrival window can still be met (the window is narrowed to
        those samples, so it may be shorter than the route's departure rule gives). A vehicle
        that departs later, or leaves its corridor, is outside what the manager protects.

        Two paths decide a request (the answer's `path`). The fast path needs no solve: the
        route's corridor without reservations, computed at start-up, is tested against the
        danger set of every reservation in the scene (the danger sets a solve would build, with
        the same margins); when every position the newcomer can take in that corridor, during
        every sample interval, keeps out of them, it is admitted with that corridor as its
        reservation and its windows. Otherwise (and for every refusal) the slow path runs the
        online pass and corridor against the reservations. When the route's whole corridor is
        not clear, the fast path tries its departure sub-windows first (the corridor without
        reservations for a departure window cut to a run of the rule's `min` samples, earliest
        first): the first clear one is admitted with that narrower `departure` window. Both
        paths keep the contract above; a fast-path reservation is larger than the solve's would
        be, so later requests may be refused where the solve's smaller one would have let them
        in, and a sub-window may start later than the solve's window would.
      parameters:
        - name: Prefer
          in: header
          required: false
          description: "`respond-async` (RFC 7240): a request that waits for its solve is answered `202` at once."
          schema:
            type: string
          example: respond-async
      requestBody:
        required: true
        content:
          application/json:
            schema:
              $ref: "#/components/schemas/Request"
            examples:
              anonymous:
                value:
                  route: A
                  earliest_departure: 0
              with_id:
                value:
                  route: B
                  earliest_departure: 0.1
                  id: bus-7
      responses:
        "200":
          description: The decision (admitted or refused); all times absolute, on the clients' clock.
          content:
            application/json:
              schema:
                $ref: "#/components/schemas/Answer"
              examples:
                admitted:
                  value:
                    id: r1
                    seq: 1
                    route: A
                    earliest_departure: 0.0
                    admitted: true
                    departure: [0.0, 0.8]
                    arrival: [2.0, 2.8000000000000003]
                    reason: null
                    suggested_departure: null
                    seconds: 0.010549559
                    cached: false
                    path: slow
                refused:
                  value:
                    id: r6
                    seq: 6
                    route: B
                    earliest_departure: 1.3
                    admitted: false
                    departure: null
                    arrival: null
                    reason:
                      kind: blocked
                      message: "feasible alone (it needs 2.20 s), but the danger sets of `r5`, `r2`, `r3` cover its way from 0.00 s to 4.20 s in x ∈ [-0.50, 0.50] m, y ∈ [-2.00, 2.00] m, and its window is [0.00 s, 3.00 s]"
                      vehicles: [r5, r2, r3]
                      times: [1.3, 5.5]
                      region:
                        x: [-0.5, 0.5]
                        "y": [-2.0, 2.0]
                      grid: []
                    suggested_departure: 1.9000000000000001
                    seconds: 0.064990835
                    cached: false
                    path: slow
        "202":
          description: "With `Prefer: respond-async`: the request waits for its solve; its answer will be at the `Location`."
          headers:
            Location:
              description: "`/requests/{id}`"
              schema:
                type: string
            Retry-After:
              description: Seconds before polling again (1).
              schema:
                type: string
          content:
            application/json:
              schema:
                $ref: "#/components/schemas/Pending"
              examples:
                pending:
                  value:
                    id: r7
                    seq: 7
                    route: B
                    earliest_departure: 2.1
                    status: pending
        "400":
          description: The body is not JSON, not a request, or holds a bad time or id.
          x-error-codes: [malformed-json, bad-request, bad-time, bad-id, bad-body]
          content:
            application/json:
              schema:
                $ref: "#/components/schemas/Error"
              examples:
                missing_field:
                  value:
                    error:
                      code: bad-request
                      message: "expected {\"route\": NAME, \"earliest_departure\": SECONDS, \"id\": optional}: missing field `earliest_departure`"
        "401":
          description: "The manager has a token, and the request does not carry it (`Authorization: Bearer <token>`)."
          x-error-codes: [unauthorized]
          headers:
            WWW-Authenticate:
              description: '`Bearer realm="islc"`, with `error="invalid_token"` when another token was given.'
              schema:
                type: string
          content:
            application/json:
              schema:
                $ref: "#/components/schemas/Error"
              examples:
                no_token:
                  value:
                    error:
                      code: unauthorized
                      message: "POST /requests needs the manager's token: send `Authorization: Bearer <token>`"
        "404":
          description: No such route.
          x-error-codes: [unknown-route]
          content:
            application/json:
              schema:
                $ref: "#/components/schemas/Error"
              examples:
                unknown_route:
                  value:
                    error:
                      code: unknown-route
                      message: no route `Z`; the routes are A, B
        "409":
          description: Time went backwards, or the id was answered before for another request.
          x-error-codes: [time-backwards, id-conflict]
          content:
            application/json:
              schema:
                $ref: "#/components/schemas/Error"
              examples:
                time_backwards:
                  value:
                    error:
                      code: time-backwards
                      message: "earliest_departure -1 is before 1.3, the latest time already answered: time goes forward only"
        "413":
          description: The body is larger than 64 KiB.
          x-error-codes: [body-too-large]
          content:
            application/json:
              schema:
                $ref: "#/components/schemas/Error"
        "500":
          description: The admission failed or panicked; nothing was recorded, and the server goes on.
          x-error-codes: [internal]
          content:
            application/json:
              schema:
                $ref: "#/components/schemas/Error"
        "503":
          description: Still loading, stopping, or the answer could not be recorded (and is not given).
          x-error-codes: [loading, stopping, database]
          content:
            application/json:
              schema:
                $ref: "#/components/schemas/Error"
  /requests/{id}:
    get:
      operationId: answer
      summary: The answer to a request, or that it still waits for its solve.
      parameters:
        - name: id
          in: path
          required: true
          schema:
            $ref: "#/components/schemas/Id"
      responses:
        "200":
          description: The answer (as `POST /requests` gives it).
          content:
            application/json:
              schema:
                $ref: "#/components/schemas/Answer"
              examples:
                answered:
                  value:
                    id: r7
                    seq: 7
                    route: B
                    earliest_departure: 2.1
                    admitted: true
                    departure: [2.1, 2.9000000000000004]
                    arrival: [4.1, 4.9]
                    reason: null
                    suggested_departure: null
                    seconds: 0.031
                    cached: false
                    path: slow
        "202":
          description: It waits for its solve.
          headers:
            Retry-After:
              description: Seconds before polling again (1).
              schema:
                type: string
          content:
            application/json:
              schema:
                $ref: "#/components/schemas/Pending"
        "400":
          description: Not a valid id.
          x-error-codes: [bad-id]
          content:
            application/json:
              schema:
                $ref: "#/components/schemas/Error"
        "404":
          description: No request has this id (never made, or it failed and recorded nothing).
          x-error-codes: [unknown-request]
          content:
            application/json:
              schema:
                $ref: "#/components/schemas/Error"
              examples:
                unknown:
                  value:
                    error:
                      code: unknown-request
                      message: no request `r99`
        "500":
          description: The worker stopped.
          x-error-codes: [internal]
          content:
            application/json:
              schema:
                $ref: "#/components/schemas/Error"
        "503":
          description: Still loading, or stopping.
          x-error-codes: [loading, stopping]
          content:
            application/json:
              schema:
                $ref: "#/components/schemas/Error"
  /reservations:
    get:
      operationId: reservations
      summary: The active reservations, in admission order, the requests waiting for their solve, and the latest time answered.
      responses:
        "200":
          description: The active reservations (expired and cancelled ones are not listed).
          content:
            application/json:
              schema:
                $ref: "#/components/schemas/Reservations"
              examples:
                two:
                  value:
                    reservations:
                      - id: r1
                        seq: 1
                        route: A
                        departure: [0.0, 0.8]
                        arrival: [2.0, 2.8000000000000003]
                      - id: bus-7
                        seq: 2
                        route: B
                        departure: [0.1, 2.9000000000000004]
                        arrival: [3.3000000000000003, 4.1]
                    pending: []
                    latest: 0.1
  /reservations/{id}:
    delete:
      operationId: cancel
      security:
        - bearer: []
        - {}
      summary: Cancel an active reservation (its vehicle left, or will not come).
      parameters:
        - name: id
          in: path
          required: true
          schema:
            $ref: "#/components/schemas/Id"
      responses:
        "200":
          description: The cancelled reservation; the cancellation is in the database before the answer.
          content:
            application/json:
              schema:
                $ref: "#/components/schemas/Cancelled"
              examples:
                cancelled:
                  value:
                    cancelled:
                      id: bus-7
                      seq: 2
                      route: B
                      departure: [0.1, 2.9000000000000004]
                      arrival: [3.3000000000000003, 4.1]
        "400":
          description: Not a valid id.
          x-error-codes: [bad-id]
          content:
            application/json:
              schema:
                $ref: "#/components/schemas/Error"
        "401":
          description: "The manager has a token, and the request does not carry it (`Authorization: Bearer <token>`)."
          x-error-codes: [unauthorized]
          headers:
            WWW-Authenticate:
              description: '`Bearer realm="islc"`, with `error="invalid_token"` when another token was given.'
              schema:
                type: string
          content:
            application/json:
              schema:
                $ref: "#/components/schemas/Error"
              examples:
                no_token_delete:
                  value:
                    error:
                      code: unauthorized
                      message: "DELETE /reservations/{id} needs the manager's token: send `Authorization: Bearer <token>`"
        "409":
          description: The request with this id still waits for its solve (cancel its reservation once it is answered).
          x-error-codes: [pending]
          content:
            application/json:
              schema:
                $ref: "#/components/schemas/Error"
        "404":
          description: No active reservation has this id (never admitted, expired, or cancelled before).
          x-error-codes: [unknown-reservation]
          content:
            application/json:
              schema:
                $ref: "#/components/schemas/Error"
              examples:
                unknown:
                  value:
                    error:
                      code: unknown-reservation
                      message: no active reservation `bus-7`
        "500":
          description: The cancellation panicked or the worker stopped.
          x-error-codes: [internal]
          content:
            application/json:
              schema:
                $ref: "#/components/schemas/Error"
        "503":
          description: Still loading, stopping, or the cancellation could not be recorded.
          x-error-codes: [loading, stopping, database]
          content:
            application/json:
              schema:
                $ref: "#/components/schemas/Error"
  /metrics:
    get:
      operationId: metrics
      summary: Prometheus text exposition format.
      description: |
        `islc_http_requests_total{endpoint}` (endpoint: health, routes, requests, request,
        reservations, reservation, metrics, page, asset, map, cells, events, other), `islc_http_errors_total{code}`,
        `islc_admissions_total`, `islc_refusals_total`, `islc_admission_seconds` (histogram of
        decision seconds, from arrival to answer, buckets 0.001 to 100),
        `islc_active_reservations`, `islc_pending_requests`, `islc_situation_cache_hits`,
        `islc_situation_cache_misses`.
      responses:
        "200":
          description: The metrics.
          content:
            text/plain; version=0.0.4; charset=utf-8:
              schema:
                type: string
              example: |
                # HELP islc_active_reservations Reservations active now
                # TYPE islc_active_reservations gauge
                islc_active_reservations 2
                # HELP islc_admissions_total Requests admitted
                # TYPE islc_admissions_total counter
                islc_admissions_total 3
  /:
    get:
      operationId: page
      summary: The manager's page (the viewer in manager mode), read-only; never needs the token.
      description: |
        The viewer of `islc view`, embedded in the binary, in its manager mode: the routes' lanes on
        the x–y grid (`GET /map`), the active reservations' corridor cells over the clients' clock
        (`GET /reservations`, `GET /cells/{id}`), arrivals and refusals as they happen
        (`GET /events`, polled four times a second) and the metrics.
      responses:
        "200":
          description: The page; its script and style are `GET /viewer.js` and `GET /viewer.css`.
          content:
            text/html; charset=utf-8:
              schema:
                type: string
  /viewer.js:
    get:
      operationId: viewer_script
      summary: The page's script (no dependencies).
      responses:
        "200":
          description: The script.
          content:
            text/javascript; charset=utf-8:
              schema:
                type: string
  /viewer.css:
    get:
      operationId: viewer_style
      summary: The page's style sheet.
      responses:
        "200":
          description: The style sheet.
          content:
            text/css; charset=utf-8:
              schema:
                type: string
  /map:
    get:
      operationId: map
      summary: The x–y grid of the corridors and each route's lane (the cells its corridor without reservations ever occupies).
      responses:
        "200":
          description: |
            The position axes and one mask per route. A mask is `nx·ny` bits, one per x–y cell in
            C order (cell `(ix, iy)` is bit `ix·ny + iy`), least significant bit first, padded to
            whole bytes, base64; a set bit is a cell inside the set.
          content:
            application/json:
              schema:
                $ref: "#/components/schemas/Map"
              examples:
                crossing_2d:
                  value:
                    mode: manager
                    x: {name: x, unit: m, lo: -2.0, hi: 2.0, n: 41}
                    y: {name: y, unit: m, lo: -2.0, hi: 2.0, n: 41}
                    step: 0.1
                    samples: 61
                    clearance: 0.5
                    routes:
                      - route: A
                        lane: "AAAA"
                      - route: B
                        lane: "AAAA"
        "500":
          description: The manager's state could not be read.
          x-error-codes: [internal]
          content:
            application/json:
              schema:
                $ref: "#/components/schemas/Error"
        "503":
          description: The manager is still loading its routes.
          x-error-codes: [loading]
          content:
            application/json:
              schema:
                $ref: "#/components/schemas/Error"
  /cells/{id}:
    get:
      operationId: cells
      summary: An active reservation's corridor cells at every sample of its frame.
      parameters:
        - name: id
          in: path
          required: true
          schema:
            $ref: "#/components/schemas/Id"
      responses:
        "200":
          description: |
            `samples` masks (as in `GET /map`), one after the other, for the times
            `origin + k·step`, `k = 0 … samples−1` on the clients' clock.
          content:
            application/json:
              schema:
                $ref: "#/components/schemas/Cells"
              examples:
                r1:
                  value:
                    id: r1
                    origin: 0.0
                    samples: 2
                    step: 0.1
                    masks: "AAAA"
        "400":
          description: Not a valid id.
          x-error-codes: [bad-id]
          content:
            application/json:
              schema:
                $ref: "#/components/schemas/Error"
        "404":
          description: No active reservation has this id.
          x-error-codes: [unknown-reservation]
          content:
            application/json:
              schema:
                $ref: "#/components/schemas/Error"
        "500":
          description: The manager's state could not be read.
          x-error-codes: [internal]
          content:
            application/json:
              schema:
                $ref: "#/components/schemas/Error"
  /events:
    get:
      operationId: events
      summary: The manager's decisions after number `after` (the latest 500 are kept).
      parameters:
        - name: after
          in: query
          required: false
          description: The number (`n`) of the last event the client has; 0 or absent for all that are kept.
          schema:
            type: integer
            minimum: 0
      responses:
        "200":
          description: |
            The events numbered above `after`, oldest first, and the number of the latest
            (`last`). Each is an admission, a refusal, a request that waits for its solve, or a
            cancellation, with the request's fields.
          content:
            application/json:
              schema:
                $ref: "#/components/schemas/Events"
              examples:
                two:
                  value:
                    events:
                      - n: 1
                        kind: admitted
                        id: r1
                        seq: 1
                        route: A
                        earliest_departure: 0.0
                        departure: [0.0, 0.8]
                        arrival: [2.0, 2.8000000000000003]
                        path: fast
                        reason: null
                      - n: 2
                        kind: cancelled
                        id: r1
                        seq: 1
                        route: A
                    last: 2
        "400":
          description: "`after` is not a whole number."
          x-error-codes: [bad-request]
          content:
            application/json:
              schema:
                $ref: "#/components/schemas/Error"
components:
  securitySchemes:
    bearer:
      type: http
      scheme: bearer
      description: |
        The token given to `islc serve` with `--token-file FILE` or `ISLC_TOKEN` (at least 16
        characters of letters, digits and `-._~+/`, e.g. `openssl rand -base64 32`); compared
        in constant time. Needed only when the manager was started with one (hence the empty
        alternative in each operation's `security`).
  responses:
    NotFound:
      description: Any path that is not one of the above.
      x-status: 404
      x-error-codes: [not-found]
      content:
        application/json:
          schema:
            $ref: "#/components/schemas/Error"
          examples:
            not_found:
              value:
                error:
                  code: not-found
                  message: no endpoint /nope
    BadHttp:
      description: |
        A request head that is not HTTP/1.x (a bad request line, a version other than 1.0 or
        1.1, a header without `:`, `Content-Length` values that are not one whole number), first
        on its connection or after good requests on a kept-alive one (their answers come first);
        the connection is closed. (A head that breaks HTTP's framing rules in other ways, such as
        a `Transfer-Encoding` the HTTP layer does not accept, gets an empty 400 from that layer.)
      x-status: 400
      x-error-codes: [bad-http]
      content:
        application/json:
          schema:
            $ref: "#/components/schemas/Error"
          examples:
            bad_version:
              value:
                error:
                  code: bad-http
                  message: "the request is not HTTP/1.x: invalid HTTP version"
    Busy:
      description: |
        The manager already serves `--max-connections` connections (by default 8192, or what the
        process's open-files limit allows); the connection is answered and closed.
      x-status: 503
      x-error-codes: [busy]
      content:
        application/json:
          schema:
            $ref: "#/components/schemas/Error"
          examples:
            busy:
              value:
                error:
                  code: busy
                  message: "the manager serves at most 8192 connections at once: retry shortly"
    MethodNotAllowed:
      description: A method not listed for a path (OPTIONS included; HEAD is answered as GET is, without the body).
      x-status: 405
      x-error-codes: [method-not-allowed]
      content:
        application/json:
          schema:
            $ref: "#/components/schemas/Error"
          examples:
            put_health:
              value:
                error:
                  code: method-not-allowed
                  message: PUT is not allowed on /health
  schemas:
    Id:
      type: string
      description: 1 to 64 characters of `A-Z a-z 0-9 . _ -`, not `.` or `..` (ids appear in URLs).
      pattern: "^(?!\\.{1,2}$)[A-Za-z0-9._-]{1,64}$"
    Window:
      type: array
      description: "`[from, to]`, seconds."
      items:
        type: number
      minItems: 2
      maxItems: 2
    Health:
      oneOf:
        - $ref: "#/components/schemas/HealthLoading"
        - $ref: "#/components/schemas/HealthReady"
    HealthLoading:
      type: object
      additionalProperties: false
      required: [status, progress]
      properties:
        status:
          const: loading
        progress:
          type: object
          additionalProperties: false
          required: [done, total, current]
          properties:
            done:
              type: integer
              minimum: 0
              description: Routes whose offline tube is loaded.
            total:
              type: integer
              minimum: 0
            current:
              type: string
              description: The route being loaded or computed (empty when none).
    HealthReady:
      type: object
      additionalProperties: false
      required: [status, progress, active_reservations, pending_requests, latest, answered_since_start]
      properties:
        status:
          const: ready
        progress:
          type: "null"
        active_reservations:
          type: integer
          minimum: 0
        pending_requests:
          type: integer
          minimum: 0
          description: Requests waiting for their solve.
        latest:
          type: [number, "null"]
          description: The latest `earliest_departure` answered (restored from the database); null before any.
        answered_since_start:
          type: integer
          minimum: 0
    Route:
      type: object
      additionalProperties: false
      required: [name, model, footprint, departure, arrival]
      properties:
        name:
          type: string
        model:
          type: string
        footprint:
          type: number
          description: Footprint radius, metres.
        departure:
          type: string
          description: The departure rule as written, relative to a request's `earliest_departure`.
        arrival:
          type: string
          description: The arrival rule as written, relative to a request's `earliest_departure`.
    Routes:
      type: object
      additionalProperties: false
      required: [routes, samples, step, horizon, scenario]
      properties:
        routes:
          type: array
          items:
            $ref: "#/components/schemas/Route"
        samples:
          type: [integer, "null"]
          description: Output samples of the horizon (null only before the file is planned).
        step:
          type: [number, "null"]
          description: Seconds between samples; suggested departures are whole numbers of it after a request.
        horizon:
          type: [number, "null"]
          description: Seconds, `(samples − 1) · step`.
        scenario:
          type: string
          description: A key of the file, grid, sampling, clearance and accuracy (a database or a traffic client for another scenario is refused).
    Request:
      type: object
      additionalProperties: false
      required: [route, earliest_departure]
      properties:
        route:
          type: string
          description: A route's name (`GET /routes`).
        earliest_departure:
          type: number
          description: Seconds on the clients' clock, finite, |t| ≤ 1e12, not before the latest time answered.
        id:
          description: Optional; without one the manager names the answer `r<seq>`.
          oneOf:
            - $ref: "#/components/schemas/Id"
            - type: "null"
    Reason:
      type: object
      description: Why a route is refused (the verdict's reason, as in `islc verify`'s `report.json`).
      additionalProperties: false
      required: [kind, message, vehicles, times, region, grid]
      properties:
        kind:
          enum: [grid, entry-outside-rules, goal-unreachable, blocked, no-departure-window, no-arrival-window]
        message:
          type: string
          description: Times inside the text are the route's own, relative to `earliest_departure`.
        vehicles:
          type: array
          description: For `blocked`, the ids of the reservations that block (all of them when no single one is enough); for `no-arrival-window`, the reservations in the scene when alone the route would arrive earlier than it can with their danger sets (their delay is then the cause).
          items:
            type: string
        times:
          description: The times concerned, absolute.
          oneOf:
            - $ref: "#/components/schemas/Window"
            - type: "null"
        region:
          oneOf:
            - $ref: "#/components/schemas/XyRegion"
            - type: "null"
        grid:
          type: array
          description: Resolution facts that may cause the verdict, each naming a lint.
          items:
            type: string
    XyRegion:
      type: object
      additionalProperties: false
      required: [x, "y"]
      properties:
        x:
          $ref: "#/components/schemas/Window"
        "y":
          $ref: "#/components/schemas/Window"
    Answer:
      type: object
      additionalProperties: false
      required: [id, seq, route, earliest_departure, admitted, departure, arrival, reason, suggested_departure, seconds, cached, path]
      properties:
        id:
          $ref: "#/components/schemas/Id"
        seq:
          type: integer
          minimum: 1
          description: Position in the admission order (given on arrival; a request that waited for its solve may be answered after later ones).
        route:
          type: string
        earliest_departure:
          type: number
        admitted:
          type: boolean
        departure:
          description: |
            The departure window (admitted), absolute; null when refused. Every output sample in
            it has entry states in the corridor that can still meet the arrival window (see the
            reservation contract under `POST /requests`).
          oneOf:
            - $ref: "#/components/schemas/Window"
            - type: "null"
        arrival:
          description: The arrival window (admitted), absolute; null when refused.
          oneOf:
            - $ref: "#/components/schemas/Window"
            - type: "null"
        reason:
          description: Why it was refused; null when admitted.
          oneOf:
            - $ref: "#/components/schemas/Reason"
            - type: "null"
        suggested_departure:
          type: [number, "null"]
          description: For a refusal, the earliest `earliest_departure + m·step` (m = 1, 2, ... up to `--suggest-within`) that would be admitted against the same reservations; null when none or admitted.
        seconds:
          type: number
          minimum: 0
          description: Seconds from its arrival at the admission worker to its answer (the admission and the suggestion search, and for a request that waited, the wait).
        cached:
          type: boolean
          description: Whether the decision came from the situation cache.
        path:
          type: string
          enum: [fast, slow]
          description: |
            Which path decided the request. `fast`: the route's corridor computed without
            reservations at start-up was clear of every reservation in the scene (a set test on
            the position cells, no solve); the answer's windows and the reservation are that
            corridor's, which holds every behaviour the solve's corridor would. `slow`: the
            online pass and corridor against the reservations (every refusal, and every request
            under `--no-fast-path`). A cached decision keeps the path that computed it; answers
            recorded before the fast path existed read `slow`.
    Reservation:
      type: object
      additionalProperties: false
      required: [id, seq, route, departure, arrival]
      properties:
        id:
          $ref: "#/components/schemas/Id"
        seq:
          type: integer
          minimum: 1
        route:
          type: string
        departure:
          $ref: "#/components/schemas/Window"
        arrival:
          $ref: "#/components/schemas/Window"
    Pending:
      type: object
      additionalProperties: false
      required: [id, seq, route, earliest_departure]
      properties:
        id:
          $ref: "#/components/schemas/Id"
        seq:
          type: integer
          minimum: 1
          description: Its place in the admission order, given when it arrived.
        route:
          type: string
        earliest_departure:
          type: number
        status:
          const: pending
    Reservations:
      type: object
      additionalProperties: false
      required: [reservations, pending, latest]
      properties:
        reservations:
          type: array
          items:
            $ref: "#/components/schemas/Reservation"
        pending:
          type: array
          description: Requests waiting for their solve, in admission order.
          items:
            $ref: "#/components/schemas/Pending"
        latest:
          type: [number, "null"]
    Cancelled:
      type: object
      additionalProperties: false
      required: [cancelled]
      properties:
        cancelled:
          $ref: "#/components/schemas/Reservation"
    Axis:
      type: object
      additionalProperties: false
      required: [name, unit, lo, hi, n]
      properties:
        name:
          type: string
        unit:
          type: string
        lo:
          type: number
        hi:
          type: number
        n:
          type: integer
          minimum: 1
    Map:
      type: object
      additionalProperties: false
      required: [mode, x, y, step, samples, clearance, routes]
      properties:
        mode:
          const: manager
        x:
          $ref: "#/components/schemas/Axis"
        y:
          $ref: "#/components/schemas/Axis"
        step:
          type: number
          description: Seconds between samples.
        samples:
          type: integer
          minimum: 1
        clearance:
          type: number
          description: The safety distance between reference points, metres.
        routes:
          type: array
          items:
            type: object
            additionalProperties: false
            required: [route, lane]
            properties:
              route:
                type: string
              lane:
                type: [string, "null"]
                description: The lane mask, base64 (null for a route without a corridor).
    Cells:
      type: object
      additionalProperties: false
      required: [id, origin, samples, step, masks]
      properties:
        id:
          $ref: "#/components/schemas/Id"
        origin:
          type: number
          description: The clients' time of the first mask, seconds.
        samples:
          type: integer
          minimum: 0
        step:
          type: [number, "null"]
        masks:
          type: string
          description: The masks, base64.
    Events:
      type: object
      additionalProperties: false
      required: [events, last]
      properties:
        events:
          type: array
          items:
            type: object
            required: [n, kind, id]
            properties:
              n:
                type: integer
                minimum: 1
              kind:
                enum: [admitted, refused, pending, cancelled]
              id:
                type: string
        last:
          type: integer
          minimum: 0
    Error:
      type: object
      additionalProperties: false
      required: [error]
      properties:
        error:
          type: object
          additionalProperties: false
          required: [code, message]
          properties:
            code:
              enum:
                - malformed-json
                - bad-request
                - bad-time
                - bad-id
                - bad-body
                - bad-http
                - unauthorized
                - unknown-route
                - unknown-reservation
                - unknown-request
                - pending
                - not-found
                - method-not-allowed
                - time-backwards
                - id-conflict
                - body-too-large
                - loading
                - stopping
                - busy
                - database
                - internal
            message:
              type: string
