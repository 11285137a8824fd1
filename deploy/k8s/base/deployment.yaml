# tactool planner pods: each runs `tactool serve` with one worker process
# per core; the service is stateless (every MPC step carries its warm
# start), so any pod can answer any step. No `replicas` here: the dev
# overlay sets 1, the prod overlay's HPA owns the count (a replicas field
# beside an HPA would reset it on every apply). gRPC probes need
# Kubernetes >= 1.24.
apiVersion: apps/v1
kind: Deployment
metadata:
  name: tactool-planner
  labels: { app: tactool-planner }
spec:
  selector:
    matchLabels: { app: tactool-planner }
  template:
    metadata:
      labels: { app: tactool-planner }
      annotations:
        prometheus.io/scrape: "true"
        prometheus.io/port: "9100"
        prometheus.io/path: /metrics
    spec:
      # > preStop + --grace-secs: running solves finish before the kill.
      terminationGracePeriodSeconds: 40
      securityContext:
        runAsNonRoot: true
        runAsUser: 65534
        runAsGroup: 65534
        seccompProfile: { type: RuntimeDefault }
      containers:
        - name: planner
          # Built by deploy/test.sh and loaded into the node (no registry):
          # never pulled. With a registry, set the image in an overlay
          # (kustomize `images:`) and drop imagePullPolicy.
          image: localhost/tactool:bookworm
          imagePullPolicy: Never
          args: ["--workers", "2", "--queue", "8", "--max-solve-ms", "5000", "--grace-secs", "30"]
          ports:
            - { name: grpc, containerPort: 50051 }
            - { name: metrics, containerPort: 9100 }
          env:
            - { name: TMPDIR, value: /tmp }
          resources:
            requests: { cpu: "2", memory: 512Mi }
            limits: { cpu: "2", memory: 1Gi }
          securityContext:
            allowPrivilegeEscalation: false
            readOnlyRootFilesystem: true
            capabilities: { drop: [ALL] }
          # The workers' socket directory: the root filesystem is read-only.
          volumeMounts:
            - { name: tmp, mountPath: /tmp }
          readinessProbe:
            grpc: { port: 50051, service: tactool.v1.Planner }
            periodSeconds: 5
          livenessProbe:
            grpc: { port: 50051 }
            periodSeconds: 10
            failureThreshold: 3
          lifecycle:
            # Let endpoints and clients drop the pod before SIGTERM.
            preStop:
              exec: { command: ["sleep", "5"] }
      volumes:
        - name: tmp
          emptyDir: { medium: Memory, sizeLimit: 16Mi }
