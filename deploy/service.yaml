apiVersion: v1
kind: Service
metadata:
  name: wheelopt
  labels:
    app.kubernetes.io/name: wheelopt
spec:
  selector:
    app.kubernetes.io/name: wheelopt
  ports:
    - name: http
      port: 80
      targetPort: http
