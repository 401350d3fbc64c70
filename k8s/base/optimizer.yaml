# Serves optimizer/solve with the solver precompiled into the image. Guaranteed QoS with one whole
# CPU, like the mpc, the state estimator and the tunnel (k8s/README.md, "Resources").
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
          # requests == limits: a pod is Guaranteed only if its init containers are too
          resources:
            requests:
              cpu: 200m
              memory: 64Mi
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
          # Guaranteed QoS, one whole CPU: with the kubelet's static CPU manager an exclusive core
          # (flight: ~8-9 % of a core, RSS peak ~90 MiB; k8s/README.md, "Resources")
          resources:
            requests:
              cpu: "1"
              memory: 512Mi
            limits:
              cpu: "1"
              memory: 512Mi
      volumes:
        - name: solver-cache
          emptyDir:
            sizeLimit: 256Mi
