# Publishes the reference horizon (30 Hz) for the MPC.
apiVersion: v1
kind: Service
metadata:
  name: trajectory-generator
  labels:
    app.kubernetes.io/name: trajectory-generator
spec:
  clusterIP: None
  selector:
    app.kubernetes.io/name: trajectory-generator
---
apiVersion: apps/v1
kind: Deployment
metadata:
  name: trajectory-generator
  labels:
    app.kubernetes.io/name: trajectory-generator
    app.kubernetes.io/component: trajectory_generator
    paced5g.io/ros: "true"
    paced5g.io/ros-client: "true"
spec:
  replicas: 1
  strategy:
    type: Recreate
  selector:
    matchLabels:
      app.kubernetes.io/name: trajectory-generator
  template:
    metadata:
      labels:
        app.kubernetes.io/name: trajectory-generator
        app.kubernetes.io/component: trajectory_generator
    spec:
      containers:
        - name: ros
          image: paced5g-edge
          command: ["/ros_entrypoint.sh"]
          args: ["/usr/local/bin/paced5g-pod", "--params", "/etc/paced5g/config/trajectory.yaml", "--params", "/etc/paced5g/config/nmpc.yaml", "--params", "/etc/paced5g/config/estimator.yaml", "--params", "/etc/paced5g/config/realtime.yaml", "paced5g_control", "trajectory_generator"]
          startupProbe:
            exec:
              command: ["/usr/local/bin/paced5g-probe", "node", "/trajectory_generator"]
            periodSeconds: 2
            timeoutSeconds: 3
            failureThreshold: 60
          readinessProbe:
            exec:
              command: ["/usr/local/bin/paced5g-probe", "node", "/trajectory_generator", "--publishes", "/reference"]
            periodSeconds: 5
            timeoutSeconds: 3
            failureThreshold: 2
          livenessProbe:
            exec:
              command: ["/usr/local/bin/paced5g-probe", "node", "/trajectory_generator"]
            periodSeconds: 10
            timeoutSeconds: 3
            failureThreshold: 3
          resources:
            requests:
              cpu: 50m
              memory: 96Mi
            limits:
              cpu: "500m"
              memory: 256Mi
