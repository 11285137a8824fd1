# tactool planner on Kubernetes. Each pod runs `tactool serve` with one
# worker process per core; the service is stateless (every MPC step carries
# its warm start), so any pod can answer any step.
apiVersion: apps/v1
kind: Deployment
metadata:
  name: tactool-planner
spec:
  replicas: 3
  selector:
    matchLabels: { app: tactool-planner }
  template:
    metadata:
      labels: { app: tactool-planner }
      annotations:
        prometheus.io/scrape: "true"
        prometheus.io/port: "9100"
    spec:
      terminationGracePeriodSeconds: 40   # > --grace-secs: running solves finish
      containers:
        - name: planner
          image: tactool:latest
          args: ["--workers", "2", "--queue", "8", "--max-solve-ms", "5000", "--grace-secs", "30"]
          ports:
            - { name: grpc, containerPort: 50051 }
            - { name: metrics, containerPort: 9100 }
          resources:
            requests: { cpu: "2", memory: 512Mi }
            limits: { cpu: "2", memory: 1Gi }
          readinessProbe:
            grpc: { port: 50051, service: tactool.v1.Planner }
            periodSeconds: 5
          livenessProbe:
            grpc: { port: 50051 }
            periodSeconds: 10
---
# Headless: gRPC keeps one HTTP/2 connection per client, so balance per
# request on the client (dns:/// + round_robin) or through an L7 proxy/mesh;
# a plain ClusterIP would pin each client to one pod.
apiVersion: v1
kind: Service
metadata:
  name: tactool-planner
spec:
  clusterIP: None
  selector: { app: tactool-planner }
  ports:
    - { name: grpc, port: 50051, targetPort: grpc }
---
apiVersion: autoscaling/v2
kind: HorizontalPodAutoscaler
metadata:
  name: tactool-planner
spec:
  scaleTargetRef: { apiVersion: apps/v1, kind: Deployment, name: tactool-planner }
  minReplicas: 2
  maxReplicas: 20
  metrics:
    - type: Resource
      resource: { name: cpu, target: { type: Utilization, averageUtilization: 70 } }
