# Serves optimizer/solve with the solver precompiled into the image. CPU: requests ~2x the measured
# mean (~9-10 % of a core in flight), limit one CPU (the solve runs in one thread: never throttled);
# not Guaranteed, so N drones do not pin N mostly idle cores (k8s/README.md, "Resources").
apiVersion: v1
kind: Service
metadata:
  name: optimizer
  labels:
    app.kubernetes.io/name: optimizer
spec:
  clusterIP: None
  selector:
    app.kubernetes.io/name: optimizer
---
apiVersion: apps/v1
kind: Deployment
metadata:
  name: optimizer
  labels:
    app.kubernetes.io/name: optimizer
    app.kubernetes.io/component: optimizer
    paced5g.io/ros: "true"
    paced5g.io/ros-client: "true"
spec:
  replicas: 1
  strategy:
    type: Recreate
  selector:
    matchLabels:
      app.kubernetes.io/name: optimizer
  template:
    metadata:
      labels:
        app.kubernetes.io/name: optimizer
        app.kubernetes.io/component: optimizer
    spec:
      initContainers:
        # The image's precompiled solver, copied to a writable volume: the cache writes next to
        # its libraries even on a hit (a temp dir, mtimes), and the root filesystem is read-only.
        - name: seed-solver-cache
          image: paced5g-edge
          imagePullPolicy: IfNotPresent
          command: ["cp", "-R", "/opt/paced5g/solver-cache/.", "/var/cache/paced5g/solver-cache/"]
          volumeMounts:
            - name: solver-cache
              mountPath: /var/cache/paced5g/solver-cache
          securityContext:
            allowPrivilegeEscalation: false
            readOnlyRootFilesystem: true
            capabilities:
              drop: ["ALL"]
          resources:
            requests:
              cpu: 10m
              memory: 32Mi
            limits:
              cpu: 200m
              memory: 64Mi
      containers:
        - name: ros
          image: paced5g-edge
          command: ["/ros_entrypoint.sh"]
          args: ["/usr/local/bin/paced5g-pod", "--params", "/etc/paced5g/config/model.yaml", "--params", "/etc/paced5g/config/nmpc.yaml", "--params", "/etc/paced5g/config/optimizer.yaml", "--params", "/etc/paced5g/config/realtime.yaml", "paced5g_control", "optimizer"]
          env:
            - name: PACED5G_SOLVER_CACHE
              value: /var/cache/paced5g/solver-cache
          volumeMounts:
            - name: solver-cache
              mountPath: /var/cache/paced5g/solver-cache
          securityContext:
            # SCHED_FIFO for the 30 Hz path's threads (paced5g_msgs.realtime; k8s/README.md, "Real-time settings")
            capabilities:
              add: ["SYS_NICE"]
          startupProbe:
            exec:
              command: ["/usr/local/bin/paced5g-probe", "node", "/optimizer"]
            periodSeconds: 2
            timeoutSeconds: 3
            failureThreshold: 60
          readinessProbe:
            exec:
              command: ["/usr/local/bin/paced5g-probe", "node", "/optimizer", "--serves", "/optimizer/solve"]
            periodSeconds: 5
            timeoutSeconds: 3
            failureThreshold: 2
          livenessProbe:
            exec:
              command: ["/usr/local/bin/paced5g-probe", "node", "/optimizer"]
            periodSeconds: 10
            timeoutSeconds: 3
            failureThreshold: 3
          resources:
            requests:
              cpu: 200m
              memory: 1Gi
            limits:
              cpu: "1"
              memory: 1Gi
      volumes:
        - name: solver-cache
          emptyDir:
            sizeLimit: 256Mi
