# wheelopt as a stateless Deployment. Each pod sizes its solve slots, rayon pool and tokio
# workers from the CPUs its cgroup allows (std::thread::available_parallelism reads the CPU
# quota), so `resources.limits.cpu` is what sets the parallelism, not the node's core count.
apiVersion: apps/v1
kind: Deployment
metadata:
  name: wheelopt
  labels:
    app.kubernetes.io/name: wheelopt
spec:
  replicas: 2
  selector:
    matchLabels:
      app.kubernetes.io/name: wheelopt
  template:
    metadata:
      labels:
        app.kubernetes.io/name: wheelopt
    spec:
      securityContext:
        runAsNonRoot: true
        runAsUser: 10001
      terminationGracePeriodSeconds: 30
      containers:
        - name: wheelopt
          image: wheelopt:latest
          imagePullPolicy: IfNotPresent
          args: ["serve"]
          env:
            - name: WHEELOPT_ADDR
              value: "0.0.0.0:8080"
            - name: WHEELOPT_LOG_FORMAT
              value: "json"
            # Drain for 10 s after SIGTERM, then cancel what is left (within the 30 s above).
            - name: WHEELOPT_SHUTDOWN_GRACE_S
              value: "10"
            # Optional bearer token for /solve, /sweep and /metrics:
            # - name: WHEELOPT_API_TOKEN
            #   valueFrom: {secretKeyRef: {name: wheelopt, key: api-token}}
          ports:
            - name: http
              containerPort: 8080
          resources:
            requests:
              cpu: "2"
              memory: 128Mi
            limits:
              cpu: "2"
              memory: 512Mi
          livenessProbe:
            httpGet: {path: /healthz, port: http}
            periodSeconds: 10
            timeoutSeconds: 2
            failureThreshold: 3
          readinessProbe:
            httpGet: {path: /readyz, port: http}
            periodSeconds: 5
            timeoutSeconds: 2
            failureThreshold: 1
          securityContext:
            allowPrivilegeEscalation: false
            readOnlyRootFilesystem: true
            capabilities: {drop: ["ALL"]}
