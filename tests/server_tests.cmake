# The network service: HTTP/metrics (no gRPC) and the gRPC server end to end.
hvs_add_test(test_http_metrics SOURCES server/test_http_metrics.cpp LIBS hvs::http)
