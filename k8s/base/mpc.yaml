# Stamps, asks the optimizer for a solve and publishes the stamped command.
apiVersion: v1
kind: Service
metadata:
  name: mpc
  labels:
    app.kubernetes.io/name: mpc
spec:
  clusterIP: None
  selector:
    app.kubernetes.io/name: mpc
---
apiVersion: apps/v1
kind: Deployment
metadata:
  name: mpc
  labels:
    app.kubernetes.io/name: mpc
    app.kubernetes.io/component: mpc
    paced5g.io/ros: "true"
    paced5g.io/ros-client: "true"
spec:
  replicas: 1
  strategy:
    type: Recreate
  selector:
    matchLabels:
      app.kubernetes.io/name: mpc
  template:
    metadata:
      labels:
        app.kubernetes.io/name: mpc
        app.kubernetes.io/component: mpc
    spec:
      containers:
        - name: ros
          image: paced5g-edge
          command: ["/ros_entrypoint.sh"]
          args: ["/usr/local/bin/paced5g-pod", "--params", "/etc/paced5g/config/model.yaml", "--params", "/etc/paced5g/config/nmpc.yaml", "--params", "/etc/paced5g/config/mpc.yaml", "--params", "/etc/paced5g/config/realtime.yaml", "paced5g_control", "mpc"]
          startupProbe:
            exec:
              command: ["/usr/local/bin/paced5g-probe", "node", "/mpc"]
            periodSeconds: 2
            timeoutSeconds: 3
            failureThreshold: 60
          readinessProbe:
            exec:
              command: ["/usr/local/bin/paced5g-probe", "node", "/mpc", "--publishes", "/cmd_stamped", "--publishes", "/mpc/diagnostics"]
            periodSeconds: 5
            timeoutSeconds: 3
            failureThreshold: 2
          livenessProbe:
            exec:
              command: ["/usr/local/bin/paced5g-probe", "node", "/mpc"]
            periodSeconds: 10
            timeoutSeconds: 3
            failureThreshold: 3
          # Guaranteed QoS, one whole CPU: with the kubelet's static CPU manager an exclusive core
          # (flight: ~5-6 % of a core, RSS peak ~50 MiB; k8s/README.md, "Resources")
          resources:
            requests:
              cpu: "1"
              memory: 256Mi
            limits:
              cpu: "1"
              memory: 256Mi
