from tests.deploy.secure_site import site_certs  # noqa: F401 - a fixture shared by this folder
